//! Figures as PNG, from plain data objects (the only module that uses
//! plotters). Text uses the Noto Sans font embedded by the `ttf-noto-sans`
//! crate through plotters' `ab_glyph` path: no system font library is
//! needed. Every figure has a title, axis labels with units and a legend
//! where there is more than one series; data with NaN or infinite values,
//! or with an empty series, is an error naming the figure, never a blank
//! picture or a panic. PNGs are encoded with the `png` crate and written
//! atomically; [`verify_png`] decodes one back and checks it.

mod draw;

pub use draw::{
    BarGroups, BoxStats, Curve, Heatmap, LinePanel, Panel, Scale, bars, box_plot, heatmap,
    line_panels, lines, lines_grid,
};

use std::path::Path;

/// Why a figure could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FigureError {
    /// The data has a NaN or infinite value.
    #[error("figure `{figure}`: series `{series}` has a non-finite value")]
    NonFinite {
        /// Figure.
        figure: String,
        /// Series.
        series: String,
    },
    /// A series or the whole figure has no data.
    #[error("figure `{figure}`: {what} is empty")]
    Empty {
        /// Figure.
        figure: String,
        /// What is empty.
        what: String,
    },
    /// Plotting failed.
    #[error("figure `{figure}`: drawing failed: {message}")]
    Draw {
        /// Figure.
        figure: String,
        /// The backend's message.
        message: String,
    },
    /// Encoding or writing failed.
    #[error("figure `{figure}`: {message}")]
    Io {
        /// Figure.
        figure: String,
        /// What failed.
        message: String,
    },
}

/// An RGB image in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// RGB8 pixels, row-major.
    pub rgb: Vec<u8>,
}

impl Image {
    /// Encode as PNG.
    pub fn to_png(&self) -> Result<Vec<u8>, String> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(|e| e.to_string())?;
            w.write_image_data(&self.rgb).map_err(|e| e.to_string())?;
        }
        Ok(out)
    }

    /// Encode and write atomically to `path`.
    pub fn save(&self, path: &Path, figure: &str) -> Result<(), FigureError> {
        let bytes = self.to_png().map_err(|message| FigureError::Io {
            figure: figure.into(),
            message,
        })?;
        crate::files::write_atomic(path, |w| w.write_all(&bytes)).map_err(|e| FigureError::Io {
            figure: figure.into(),
            message: e.to_string(),
        })
    }
}

/// What [`verify_png`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PngInfo {
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Number of distinct colours (capped at 1000).
    pub colours: usize,
}

/// Decode a PNG file and check it is not blank (more than one colour).
pub fn verify_png(path: &Path) -> Result<PngInfo, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    verify_png_bytes(&bytes, &path.display().to_string())
}

/// Decode PNG bytes (named `name` in messages) and check the image is not
/// blank (more than one colour).
pub fn verify_png_bytes(png_bytes: &[u8], name: &str) -> Result<PngInfo, String> {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder
        .read_info()
        .map_err(|e| format!("{name}: not a PNG: {e}"))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("{name}: cannot decode: {e}"))?;
    let bytes = &buf[..info.buffer_size()];
    let px = info.color_type.samples();
    let mut colours = std::collections::HashSet::new();
    for p in bytes.chunks(px) {
        colours.insert(p.to_vec());
        if colours.len() >= 1000 {
            break;
        }
    }
    if colours.len() < 2 {
        return Err(format!("{name}: blank image (one colour)"));
    }
    Ok(PngInfo {
        width: info.width,
        height: info.height,
        colours: colours.len(),
    })
}

fn check_finite(figure: &str, series: &str, v: &[f64]) -> Result<(), FigureError> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(FigureError::NonFinite {
            figure: figure.into(),
            series: series.into(),
        });
    }
    Ok(())
}

fn check_nonempty(figure: &str, what: &str, len: usize) -> Result<(), FigureError> {
    if len == 0 {
        return Err(FigureError::Empty {
            figure: figure.into(),
            what: what.into(),
        });
    }
    Ok(())
}
