//! The drawing functions: stacked time panels, line charts, heat maps, box
//! plots and grouped bars.

use super::{FigureError, Image, check_finite, check_nonempty};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::sync::Once;

const FONT: &str = "sans-serif";
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Tick label for a linear axis spanning `span`: plain decimals where they
/// are readable, scientific notation for tiny or huge values.
fn tick(v: f64, span: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if span < 1e-3 || v.abs() >= 1e5 {
        return format!("{v:.1e}");
    }
    let digits = (-(span.log10().floor()) + 1.0).clamp(0.0, 6.0) as usize;
    format!("{v:.digits$}")
}

/// Tick label for a log axis.
fn log_tick(v: &f64) -> String {
    let e = v.log10();
    if (e - e.round()).abs() < 1e-6 {
        format!("1e{}", e.round() as i32)
    } else {
        format!("{v:.1e}")
    }
}

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; if it were not, text would be missing
        // and verify_png would still see the drawn lines.
        let _ = register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR);
        let _ = register_font(FONT, FontStyle::Bold, ttf_noto_sans::REGULAR);
    });
}

fn draw_err<E: std::fmt::Debug>(figure: &str) -> impl Fn(E) -> FigureError + '_ {
    move |e| FigureError::Draw {
        figure: figure.into(),
        message: format!("{e:?}"),
    }
}

/// The legend box every chart uses.
fn legend<'a, 'b, X, Y>(
    figure: &str,
    chart: &mut ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
    size: u32,
) -> Result<(), FigureError>
where
    X: Ranged,
    Y: Ranged,
    'b: 'a,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT, size))
        .draw()
        .map_err(draw_err(figure))
}

fn render(
    figure: &str,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), FigureError>,
) -> Result<Image, FigureError> {
    fonts();
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err(figure))?;
        f(&root)?;
        root.present().map_err(draw_err(figure))?;
    }
    Ok(Image {
        width: size.0,
        height: size.1,
        rgb,
    })
}

fn range(
    figure: &str,
    values: impl Iterator<Item = f64>,
    log: bool,
) -> Result<(f64, f64), FigureError> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if log && v <= 0.0 {
            continue;
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return Err(FigureError::Empty {
            figure: figure.into(),
            what: "the data range".into(),
        });
    }
    if log {
        if hi <= lo {
            hi = lo * 10.0;
        }
        Ok((lo / 1.5, hi * 1.5))
    } else {
        let pad = if hi > lo {
            0.05 * (hi - lo)
        } else {
            lo.abs().max(1.0) * 0.1
        };
        Ok((lo - pad, hi + pad))
    }
}

/// A named (x, y) series.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend name.
    pub name: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
}

/// One panel of a stacked time figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// Lines.
    pub curves: Vec<Curve>,
    /// A band (x, lo, hi) drawn shaded behind the lines.
    pub band: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// Intervals [a, b) shaded in red (alarms).
    pub shaded: Vec<(f64, f64)>,
    /// Vertical markers (fault onsets) with a label.
    pub markers: Vec<(f64, String)>,
    /// Drawn instead of the chart (e.g. "zero by design"): for a panel whose
    /// data would only give a degenerate axis.
    pub note: Option<String>,
}

fn check_curves(figure: &str, curves: &[Curve]) -> Result<(), FigureError> {
    check_nonempty(figure, "the list of series", curves.len())?;
    for c in curves {
        check_nonempty(
            figure,
            &format!("series `{}`", c.name),
            c.x.len().min(c.y.len()),
        )?;
        check_finite(figure, &c.name, &c.x)?;
        check_finite(figure, &c.name, &c.y)?;
    }
    Ok(())
}

/// Stacked panels over a shared x axis (time).
///
/// Long (135 lines) on purpose: one chart's drawing in plotters' builder
/// style, each step on the same chart and coordinate system, whose types
/// (backend, coordinates, series labels) make the steps awkward to pass
/// to functions of their own.
pub fn line_panels(
    figure: &str,
    title: &str,
    x_label: &str,
    panels: &[Panel],
    size: (u32, u32),
) -> Result<Image, FigureError> {
    check_nonempty(figure, "the list of panels", panels.len())?;
    for p in panels.iter().filter(|p| p.note.is_none()) {
        check_curves(figure, &p.curves)?;
        if let Some((x, lo, hi)) = &p.band {
            check_finite(figure, "band", x)?;
            check_finite(figure, "band", lo)?;
            check_finite(figure, "band", hi)?;
        }
    }
    render(figure, size, |root| {
        let body = root.titled(title, (FONT, 26)).map_err(draw_err(figure))?;
        let areas = body.split_evenly((panels.len(), 1));
        for (area, p) in areas.iter().zip(panels) {
            if let Some(note) = &p.note {
                let (w, h) = area.dim_in_pixel();
                let inner = area
                    .titled(&p.title, (FONT, 18))
                    .map_err(draw_err(figure))?;
                inner
                    .draw(&Text::new(
                        note.clone(),
                        (w as i32 / 2, h as i32 / 3),
                        (FONT, 18).into_font().color(&BLACK.mix(0.7)).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Center,
                                plotters::style::text_anchor::VPos::Center,
                            ),
                        ),
                    ))
                    .map_err(draw_err(figure))?;
                continue;
            }
            let xs = p.curves.iter().flat_map(|c| c.x.iter().copied());
            let (x0, x1) = range(figure, xs, false)?;
            let x1 = x1.max(x0 + 1e-9);
            let mut ys: Vec<f64> = p.curves.iter().flat_map(|c| c.y.iter().copied()).collect();
            if let Some((_, lo, hi)) = &p.band {
                ys.extend(lo.iter().chain(hi));
            }
            let (y0, y1) = range(figure, ys.into_iter(), false)?;
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, (FONT, 18))
                .margin(8)
                .x_label_area_size(38)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(draw_err(figure))?;
            let (xs, ys) = (x1 - x0, y1 - y0);
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(&p.y_label)
                .x_label_formatter(&|v| tick(*v, xs))
                .y_label_formatter(&|v| tick(*v, ys))
                .label_style((FONT, 14))
                .axis_desc_style((FONT, 15))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(draw_err(figure))?;
            chart
                .draw_series(
                    p.shaded
                        .iter()
                        .map(|(a, b)| Rectangle::new([(*a, y0), (*b, y1)], RED.mix(0.18).filled())),
                )
                .map_err(draw_err(figure))?;
            if let Some((x, lo, hi)) = &p.band {
                let mut poly: Vec<(f64, f64)> = x.iter().copied().zip(hi.iter().copied()).collect();
                poly.extend(x.iter().copied().zip(lo.iter().copied()).rev());
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        poly,
                        RGBColor(120, 120, 120).mix(0.25).filled(),
                    )))
                    .map_err(draw_err(figure))?
                    .label("threshold band")
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x, y - 5), (x + 18, y + 5)],
                            RGBColor(120, 120, 120).mix(0.4).filled(),
                        )
                    });
            }
            for (i, c) in p.curves.iter().enumerate() {
                let col = colour(i);
                chart
                    .draw_series(LineSeries::new(
                        c.x.iter().copied().zip(c.y.iter().copied()),
                        col.stroke_width(1),
                    ))
                    .map_err(draw_err(figure))?
                    .label(&c.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                    });
            }
            for (t, label) in &p.markers {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(*t, y0), (*t, y1)],
                        BLACK.mix(0.6).stroke_width(1),
                    )))
                    .map_err(draw_err(figure))?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        label.clone(),
                        (*t, y1),
                        (FONT, 13).into_font().color(&BLACK),
                    )))
                    .map_err(draw_err(figure))?;
            }
            if !p.shaded.is_empty() {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x0, y0)],
                        RED.mix(0.18).filled(),
                    )))
                    .map_err(draw_err(figure))?
                    .label("alarm")
                    .legend(|(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 18, y + 5)], RED.mix(0.3).filled())
                    });
            }
            legend(figure, &mut chart, SeriesLabelPosition::UpperLeft, 13)?;
        }
        Ok(())
    })
}

/// Which axes of [`lines`] are logarithmic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Both linear.
    Linear,
    /// Log y.
    LogY,
    /// Log x (values below the floor are drawn at it).
    LogX,
}

/// One chart of [`lines_grid`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    /// Title of the chart.
    pub title: String,
    /// Axis labels with units.
    pub labels: (String, String),
    /// Curves.
    pub curves: Vec<Curve>,
    /// Axis scales.
    pub scale: Scale,
    /// A fixed x range (values outside are clamped to it).
    pub x_range: Option<(f64, f64)>,
}

/// A line chart of several curves with point markers on short curves.
pub fn lines(
    figure: &str,
    title: &str,
    (x_label, y_label): (&str, &str),
    curves: &[Curve],
    scale: Scale,
    size: (u32, u32),
) -> Result<Image, FigureError> {
    let panel = LinePanel {
        title: String::new(),
        labels: (x_label.into(), y_label.into()),
        curves: curves.to_vec(),
        scale,
        x_range: None,
    };
    lines_grid(figure, title, &[panel], (1, 1), size)
}

/// Several line charts in a grid of (rows, columns) under one title.
pub fn lines_grid(
    figure: &str,
    title: &str,
    panels: &[LinePanel],
    (rows, cols): (usize, usize),
    size: (u32, u32),
) -> Result<Image, FigureError> {
    check_nonempty(figure, "the list of charts", panels.len())?;
    for p in panels {
        check_curves(figure, &p.curves)?;
        if p.scale == Scale::LogY && p.curves.iter().all(|c| c.y.iter().all(|v| *v <= 0.0)) {
            return Err(FigureError::Empty {
                figure: figure.into(),
                what: "the positive data of the log axis".into(),
            });
        }
    }
    render(figure, size, |root| {
        let body = root.titled(title, (FONT, 24)).map_err(draw_err(figure))?;
        let areas = body.split_evenly((rows, cols));
        for (area, p) in areas.iter().zip(panels) {
            draw_lines(figure, area, p)?;
        }
        Ok(())
    })
}

fn draw_lines(
    figure: &str,
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    p: &LinePanel,
) -> Result<(), FigureError> {
    let curves = &p.curves;
    let log_y = p.scale == Scale::LogY;
    let log_x = p.scale == Scale::LogX;
    let (x_label, y_label) = (&p.labels.0, &p.labels.1);
    let (x0, x1) = match p.x_range {
        Some(r) => r,
        None => range(
            figure,
            curves.iter().flat_map(|c| c.x.iter().copied()),
            log_x,
        )?,
    };
    let (y0, y1) = range(
        figure,
        curves.iter().flat_map(|c| c.y.iter().copied()),
        log_y,
    )?;
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, (FONT, 18))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart.map_err(draw_err(figure))?;
            let xs = x1 - x0;
            let integer_x = curves.iter().all(|c| c.x.iter().all(|v| v.fract() == 0.0));
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .x_label_formatter(&|v| {
                    if log_x {
                        log_tick(v)
                    } else if integer_x {
                        format!("{v:.0}")
                    } else {
                        tick(*v, xs)
                    }
                })
                .y_label_formatter(&|v| {
                    if log_y {
                        log_tick(v)
                    } else {
                        tick(*v, y1 - y0)
                    }
                })
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 16))
                .draw()
                .map_err(draw_err(figure))?;
            for (i, c) in curves.iter().enumerate() {
                let col = colour(i);
                let width = if c.name.ends_with(" mean") { 1 } else { 3 };
                let pts: Vec<(f64, f64)> =
                    c.x.iter()
                        .copied()
                        .zip(c.y.iter().copied())
                        .filter(|(_, y)| !log_y || *y > 0.0)
                        .map(|(x, y)| (x.clamp(x0, x1), y))
                        .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), col.stroke_width(width)))
                    .map_err(draw_err(figure))?
                    .label(&c.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(width))
                    });
                if pts.len() <= 30 && width > 1 {
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, col.filled())))
                        .map_err(draw_err(figure))?;
                }
            }
            legend(figure, &mut chart, SeriesLabelPosition::UpperRight, 14)?;
        }};
    }
    match p.scale {
        Scale::LogY => finish!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale())),
        Scale::LogX => finish!(b.build_cartesian_2d((x0..x1).log_scale(), y0..y1)),
        Scale::Linear => finish!(b.build_cartesian_2d(x0..x1, y0..y1)),
    }
    Ok(())
}

/// A matrix of non-negative values with row and column labels; colours
/// run from white (0) to red (the largest value), and the x label says so.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Row labels (top to bottom).
    pub rows: Vec<String>,
    /// Column labels.
    pub cols: Vec<String>,
    /// `values[row][col]`.
    pub values: Vec<Vec<f64>>,
}

/// A heat map with the numbers written in the cells.
pub fn heatmap(
    figure: &str,
    title: &str,
    (x_label, y_label): (&str, &str),
    h: &Heatmap,
    size: (u32, u32),
) -> Result<Image, FigureError> {
    check_nonempty(figure, "the matrix", h.rows.len().min(h.cols.len()))?;
    for (r, row) in h.values.iter().enumerate() {
        check_finite(figure, &format!("row {}", r + 1), row)?;
    }
    let (nr, nc) = (h.rows.len(), h.cols.len());
    let top = h.values.iter().flatten().copied().fold(0.0, f64::max);
    let integer = h.values.iter().flatten().all(|v| v.fract() == 0.0);
    let number = |v: f64| {
        if integer {
            format!("{v:.0}")
        } else {
            format!("{v:.3}")
        }
    };
    let x_desc = format!("{x_label}   (colour: white 0 to red {})", number(top));
    render(figure, size, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(90)
            .build_cartesian_2d(
                (0..nc as i32 - 1).into_segmented(),
                (0..nr as i32 - 1).into_segmented(),
            )
            .map_err(draw_err(figure))?;
        let cols = h.cols.clone();
        let rows = h.rows.clone();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&x_desc)
            .y_desc(y_label)
            .x_labels(nc)
            .y_labels(nr)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => cols.get(*i as usize).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => {
                    rows.get(nr - 1 - *i as usize).cloned().unwrap_or_default()
                }
                _ => String::new(),
            })
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(draw_err(figure))?;
        for (r, row) in h.values.iter().enumerate() {
            let y = (nr - 1 - r) as i32;
            for (c, v) in row.iter().enumerate() {
                let v = if top > 0.0 {
                    (v / top).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let shade = (255.0 * (1.0 - v)) as u8;
                let fill = RGBColor(255, shade, shade);
                let x = c as i32;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [
                            (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                            (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
                        ],
                        fill.filled(),
                    )))
                    .map_err(draw_err(figure))?;
                let ink = if v > 0.6 { WHITE } else { BLACK };
                chart
                    .draw_series(std::iter::once(Text::new(
                        number(row[c]),
                        (SegmentValue::CenterOf(x), SegmentValue::CenterOf(y)),
                        (FONT, 18).into_font().color(&ink).pos(
                            plotters::style::text_anchor::Pos::new(
                                plotters::style::text_anchor::HPos::Center,
                                plotters::style::text_anchor::VPos::Center,
                            ),
                        ),
                    )))
                    .map_err(draw_err(figure))?;
            }
        }
        Ok(())
    })
}

/// Five numbers of a box: whisker low, q1, median, q3, whisker high.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxStats {
    /// Lower whisker.
    pub low: f64,
    /// First quartile.
    pub q1: f64,
    /// Median.
    pub median: f64,
    /// Third quartile.
    pub q3: f64,
    /// Upper whisker.
    pub high: f64,
}

/// Box plots in groups: `groups[g]` = (group label, boxes), one colour per
/// box index (with its legend name in `box_names`).
pub fn box_plot(
    figure: &str,
    title: &str,
    y_label: &str,
    box_names: &[String],
    groups: &[(String, Vec<Option<BoxStats>>)],
    size: (u32, u32),
) -> Result<Image, FigureError> {
    check_nonempty(figure, "the list of groups", groups.len())?;
    let all: Vec<f64> = groups
        .iter()
        .flat_map(|(_, b)| {
            b.iter()
                .flatten()
                .flat_map(|s| [s.low, s.q1, s.median, s.q3, s.high])
        })
        .collect();
    check_finite(figure, "boxes", &all)?;
    check_nonempty(figure, "the set of boxes with data", all.len())?;
    let n = groups.len();
    let k = box_names.len().max(1);
    render(figure, size, |root| {
        let (y0, y1) = range(figure, all.iter().copied().chain([0.0]), false)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((0..n as i32 - 1).into_segmented(), y0..y1)
            .map_err(draw_err(figure))?;
        let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
        chart
            .configure_mesh()
            .x_labels(n)
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
                _ => String::new(),
            })
            .y_desc(y_label)
            .x_desc("fault")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(draw_err(figure))?;
        // Draw in pixel space within each group: plotters' segmented axis has
        // no fractional positions, so boxes are placed by a second, plain
        // f64 chart sharing the plotting area.
        let area = chart.plotting_area().strip_coord_spec();
        let mut inner = ChartBuilder::on(&area)
            .build_cartesian_2d(0.0..n as f64, y0..y1)
            .map_err(draw_err(figure))?;
        for (g, (_, boxes)) in groups.iter().enumerate() {
            for (b, s) in boxes.iter().enumerate() {
                let Some(s) = s else { continue };
                let w = 0.8 / k as f64;
                let xa = g as f64 + 0.1 + b as f64 * w + 0.1 * w;
                let xb = xa + 0.8 * w;
                let xm = 0.5 * (xa + xb);
                let col = colour(b);
                let elems: Vec<DynElement<BitMapBackend, (f64, f64)>> = vec![
                    Rectangle::new([(xa, s.q1), (xb, s.q3)], col.mix(0.35).filled()).into_dyn(),
                    Rectangle::new([(xa, s.q1), (xb, s.q3)], col.stroke_width(1)).into_dyn(),
                    PathElement::new(vec![(xa, s.median), (xb, s.median)], BLACK.stroke_width(2))
                        .into_dyn(),
                    PathElement::new(vec![(xm, s.low), (xm, s.q1)], col.stroke_width(1)).into_dyn(),
                    PathElement::new(vec![(xm, s.q3), (xm, s.high)], col.stroke_width(1))
                        .into_dyn(),
                ];
                inner.draw_series(elems).map_err(draw_err(figure))?;
            }
        }
        for (b, name) in box_names.iter().enumerate() {
            let col = colour(b);
            inner
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, y0), (0.0, y0)],
                    col.filled(),
                )))
                .map_err(draw_err(figure))?
                .label(name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], col.mix(0.5).filled())
                });
        }
        legend(figure, &mut inner, SeriesLabelPosition::UpperRight, 14)?;
        Ok(())
    })
}

fn draw_bar_series<'a, 'b, Y>(
    figure: &str,
    inner: &mut ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, Y>,
    >,
    data: &BarGroups,
    floor: f64,
) -> Result<(), FigureError>
where
    Y: Ranged<ValueType = f64>,
    'b: 'a,
{
    let (n, k) = (data.groups.len(), data.series.len());
    let w = 0.8 / k as f64;
    for s in 0..k {
        let col = colour(s);
        let rects: Vec<Rectangle<(f64, f64)>> = (0..n)
            .map(|g| {
                let v = data.values[g][s].max(floor);
                let xa = g as f64 + 0.1 + s as f64 * w;
                Rectangle::new([(xa, floor), (xa + 0.9 * w, v)], col.filled())
            })
            .collect();
        inner
            .draw_series(rects)
            .map_err(draw_err(figure))?
            .label(&data.series[s])
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], col.filled()));
    }
    legend(figure, inner, SeriesLabelPosition::UpperLeft, 14)?;
    Ok(())
}

/// Grouped bars: `values[g][s]` for group g and series s.
#[derive(Debug, Clone, PartialEq)]
pub struct BarGroups {
    /// Group labels (x axis).
    pub groups: Vec<String>,
    /// Series names (legend).
    pub series: Vec<String>,
    /// `values[group][series]`.
    pub values: Vec<Vec<f64>>,
}

/// Grouped bar chart, optionally on a log axis (non-positive values are
/// drawn at the axis floor `log_floor`).
pub fn bars(
    figure: &str,
    title: &str,
    (x_label, y_label): (&str, &str),
    data: &BarGroups,
    log_floor: Option<f64>,
    size: (u32, u32),
) -> Result<Image, FigureError> {
    check_nonempty(figure, "the list of groups", data.groups.len())?;
    check_nonempty(figure, "the list of series", data.series.len())?;
    for (g, row) in data.values.iter().enumerate() {
        check_finite(figure, &data.groups[g], row)?;
    }
    let n = data.groups.len();
    render(figure, size, |root| {
        let vals = data.values.iter().flatten().copied();
        let (ylo, yhi) = match log_floor {
            Some(floor) => {
                let (_, hi) = range(figure, vals.chain([floor * 10.0]), true)?;
                (floor, hi)
            }
            None => {
                let (_, hi) = range(figure, vals.chain([0.0]), false)?;
                (0.0, hi.max(1e-12))
            }
        };
        let labels = data.groups.clone();
        let mut b = ChartBuilder::on(root);
        b.caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80);
        macro_rules! finish {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(draw_err(figure))?;
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(n)
                    .x_label_formatter(&|v| match v {
                        SegmentValue::CenterOf(i) => {
                            labels.get(*i as usize).cloned().unwrap_or_default()
                        }
                        _ => String::new(),
                    })
                    .x_desc(x_label)
                    .y_desc(y_label)
                    .y_label_formatter(&|v: &f64| {
                        if log_floor.is_some() {
                            log_tick(v)
                        } else {
                            tick(*v, yhi - ylo)
                        }
                    })
                    .label_style((FONT, 15))
                    .axis_desc_style((FONT, 16))
                    .draw()
                    .map_err(draw_err(figure))?;
                let area = chart.plotting_area().strip_coord_spec();
                if log_floor.is_some() {
                    let mut inner = ChartBuilder::on(&area)
                        .build_cartesian_2d(0.0..n as f64, (ylo..yhi).log_scale())
                        .map_err(draw_err(figure))?;
                    draw_bar_series(figure, &mut inner, data, ylo)?;
                } else {
                    let mut inner = ChartBuilder::on(&area)
                        .build_cartesian_2d(0.0..n as f64, ylo..yhi)
                        .map_err(draw_err(figure))?;
                    draw_bar_series(figure, &mut inner, data, ylo)?;
                }
            }};
        }
        if log_floor.is_some() {
            finish!(
                b.build_cartesian_2d((0..n as i32 - 1).into_segmented(), (ylo..yhi).log_scale())
            );
        } else {
            finish!(b.build_cartesian_2d((0..n as i32 - 1).into_segmented(), ylo..yhi));
        }
        Ok(())
    })
}
