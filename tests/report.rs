//! Figures and the whole `report` study.

use std::path::Path;
use uio_fdi::report::{
    self, BarGroups, BoxStats, Curve, FigureError, Heatmap, Panel, Scale, verify_png,
};
use uio_fdi::study::{StudySettings, run, write};

fn curve(name: &str, y: Vec<f64>) -> Curve {
    Curve {
        name: name.into(),
        x: (0..y.len()).map(|i| i as f64).collect(),
        y,
    }
}

#[test]
fn every_figure_kind_renders_and_decodes() {
    let dir = tempfile::tempdir().unwrap();
    let panel = Panel {
        title: "p".into(),
        y_label: "r (rad)".into(),
        curves: vec![curve("r1", vec![0.0, 1.0, -0.5, 0.2])],
        band: Some((vec![0.0, 3.0], vec![-1.0, -1.0], vec![1.0, 1.0])),
        shaded: vec![(1.0, 2.0)],
        markers: vec![(1.5, "f1".into())],
        note: None,
    };
    let boxes = vec![(
        "f1".to_string(),
        vec![
            Some(BoxStats {
                low: 0.0,
                q1: 0.1,
                median: 0.2,
                q3: 0.3,
                high: 0.5,
            }),
            None,
        ],
    )];
    let images = [
        (
            "panels",
            report::line_panels(
                "panels",
                "Panels",
                "time (s)",
                &[panel.clone(), panel],
                (800, 600),
            ),
        ),
        (
            "lines",
            report::lines(
                "lines",
                "Lines",
                ("x (-)", "y (-)"),
                &[curve("a", vec![1.0, 0.1, 0.01])],
                Scale::LogY,
                (640, 480),
            ),
        ),
        (
            "logx",
            report::lines(
                "logx",
                "ROC",
                ("x (-)", "y (-)"),
                &[Curve {
                    name: "a".into(),
                    x: vec![0.01, 1.0, 100.0],
                    y: vec![0.0, 0.5, 1.0],
                }],
                Scale::LogX,
                (640, 480),
            ),
        ),
        (
            "heat",
            report::heatmap(
                "heat",
                "Heat",
                ("residual", "fault"),
                &Heatmap {
                    rows: vec!["f1".into(), "f2".into()],
                    cols: vec!["r1".into(), "r2".into()],
                    values: vec![vec![1.0, 0.0], vec![0.25, 0.5]],
                },
                (500, 400),
            ),
        ),
        (
            "box",
            report::box_plot(
                "box",
                "Box",
                "delay (s)",
                &["a".into(), "b".into()],
                &boxes,
                (600, 400),
            ),
        ),
        (
            "bars",
            report::bars(
                "bars",
                "Bars",
                ("g", "v"),
                &BarGroups {
                    groups: vec!["a".into(), "b".into()],
                    series: vec!["s".into()],
                    values: vec![vec![1e-3], vec![0.0]],
                },
                Some(1e-6),
                (600, 400),
            ),
        ),
        (
            "linbars",
            report::bars(
                "linbars",
                "Bars",
                ("g", "v"),
                &BarGroups {
                    groups: vec!["a".into()],
                    series: vec!["s".into(), "t".into()],
                    values: vec![vec![2.0, 3.0]],
                },
                None,
                (600, 400),
            ),
        ),
    ];
    for (name, img) in images {
        let img = img.unwrap_or_else(|e| panic!("{name}: {e}"));
        let path = dir.path().join(format!("{name}.png"));
        img.save(&path, name).unwrap();
        let info = verify_png(&path).unwrap();
        assert_eq!((info.width, info.height), (img.width, img.height), "{name}");
        assert!(info.colours > 10, "{name}: {} colours", info.colours);
    }
}

#[test]
fn bad_data_is_an_error_not_a_picture() {
    let nan = report::lines(
        "f",
        "t",
        ("x", "y"),
        &[curve("bad", vec![1.0, f64::NAN])],
        Scale::Linear,
        (200, 200),
    );
    assert!(
        matches!(nan, Err(FigureError::NonFinite { ref series, .. }) if series == "bad"),
        "{nan:?}"
    );
    let empty = report::lines(
        "f",
        "t",
        ("x", "y"),
        &[curve("none", vec![])],
        Scale::Linear,
        (200, 200),
    );
    assert!(matches!(empty, Err(FigureError::Empty { .. })), "{empty:?}");
    let no_series = report::line_panels("f", "t", "x", &[], (200, 200));
    assert!(no_series.unwrap_err().to_string().contains("figure `f`"));
    let inf = report::heatmap(
        "h",
        "t",
        ("x", "y"),
        &Heatmap {
            rows: vec!["a".into()],
            cols: vec!["b".into()],
            values: vec![vec![f64::INFINITY]],
        },
        (200, 200),
    );
    assert!(matches!(inf, Err(FigureError::NonFinite { .. })));
    let nobox = report::box_plot(
        "b",
        "t",
        "y",
        &["a".into()],
        &[("f1".into(), vec![None])],
        (200, 200),
    );
    assert!(matches!(nobox, Err(FigureError::Empty { .. })));
    let nonpos = report::lines(
        "l",
        "t",
        ("x", "y"),
        &[curve("z", vec![0.0, -1.0])],
        Scale::LogY,
        (200, 200),
    );
    assert!(matches!(nonpos, Err(FigureError::Empty { .. })));
}

#[test]
fn verify_rejects_blank_and_non_png() {
    let dir = tempfile::tempdir().unwrap();
    let blank = report::Image {
        width: 10,
        height: 10,
        rgb: vec![255; 300],
    };
    let p = dir.path().join("blank.png");
    blank.save(&p, "blank").unwrap();
    assert!(verify_png(&p).unwrap_err().contains("blank"));
    let q = dir.path().join("text.png");
    std::fs::write(&q, "not a png").unwrap();
    assert!(verify_png(&q).unwrap_err().contains("not a PNG"));
    let empty = dir.path().join("empty.png");
    std::fs::write(&empty, "").unwrap();
    assert!(verify_png(&empty).is_err());
}

#[test]
fn quick_study_writes_every_figure_and_the_index() {
    let dir = tempfile::tempdir().unwrap();
    let s = StudySettings::new(
        Path::new("designs").into(),
        dir.path().into(),
        Some(3),
        true,
    );
    let results = run(&s, &|_| {}).unwrap();
    let out = write(&results, &|_| {}).unwrap();
    let generators = [
        "published",
        "hybrid",
        "hybrid-none",
        "qp",
        "ga",
        "analytic",
        "ekf",
    ];
    let mut expected: Vec<(String, (u32, u32))> = vec![
        ("faults_disturbances.png".into(), (1200, 800)),
        ("ga_convergence.png".into(), (1100, 800)),
        ("delays.png".into(), (1300, 800)),
        ("false_alarms.png".into(), (1300, 800)),
        ("sizes.png".into(), (1300, 800)),
        ("conditions.png".into(), (1400, 800)),
    ];
    for g in generators {
        expected.push((format!("residuals_{g}.png"), (1300, 1300)));
        expected.push((format!("confusion_{g}.png"), (1000, 750)));
    }
    for t in ["fixed", "adaptive", "online", "cusum", "glr"] {
        expected.push((format!("statistics_{t}.png"), (1300, 220 * 7 + 80)));
        expected.push((format!("roc_{t}.png"), (1500, 700)));
    }
    assert_eq!(out.figures.len(), expected.len(), "{:?}", out.figures);
    let index = std::fs::read_to_string(&out.index).unwrap();
    for (f, size) in &expected {
        let info = verify_png(&dir.path().join(f)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((info.width, info.height), *size, "{f}");
        assert!(info.colours > 10, "{f} looks blank");
        assert!(
            index.contains(&format!("]({f})")),
            "index does not link {f}"
        );
    }
    assert!(
        index.contains("| hybrid | glr (extrapolated) |"),
        "comparison table"
    );
    assert!(index.contains("Detectable under exact disturbance decoupling: f1 no"));
    // The settings text comes from the settings used.
    assert!(index.contains(&format!("- {} Monte Carlo runs per scenario", 3)));
    for g in ["hybrid", "qp", "ga", "analytic", "hybrid-none"] {
        assert!(
            dir.path()
                .join(format!("observers/{g}.observer.yaml"))
                .exists()
        );
    }
    // The shipped detector is rebuilt from its own settings and evaluated
    // (quick: shorter calibration, so not compared with the shipped bytes).
    let rebuilt = dir.path().join("detectors/paper.detector.yaml");
    let file = uio_fdi::detection::DetectorFile::load(&rebuilt).unwrap();
    let shipped =
        uio_fdi::detection::DetectorFile::load(Path::new("designs/detectors/paper.detector.yaml"))
            .unwrap();
    assert_eq!(
        (&file.test, &file.generators),
        (&shipped.test, &shipped.generators)
    );
    assert!(index.contains("## The shipped detectors"));
    assert!(
        index.contains("| paper | kinematic-trapezoid + ekf |"),
        "shipped table"
    );
    assert!(index.contains("not compared (quick)"));
    // The numbers without the drawing.
    let yaml = uio_fdi::files::to_yaml(&results).unwrap();
    let v: serde_yaml::Value = serde_yaml::from_str(&yaml).unwrap();
    assert_eq!(
        v["results"].as_sequence().unwrap().len(),
        results.results.len()
    );
    assert!(results.results.iter().any(|r| r.detector == "ekf/glr"));
}
