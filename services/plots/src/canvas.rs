//! An in-memory RGB canvas that ends up as a PNG file.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};

/// Pixel size of every figure.
pub const FIGURE_SIZE: (u32, u32) = (1200, 800);

/// The pixels of one figure, 8-bit RGB, row by row.
pub(crate) struct Canvas {
    pub(crate) size: (u32, u32),
    pub(crate) pixels: Vec<u8>,
}

impl Canvas {
    pub(crate) fn new(size: (u32, u32)) -> Self {
        Self {
            size,
            pixels: vec![255; size.0 as usize * size.1 as usize * 3],
        }
    }

    /// Write the canvas as a PNG file.
    pub(crate) fn save(&self, path: &Path) -> Result<()> {
        let context = || format!("cannot write {}", path.display());
        let file = File::create(path).with_context(context)?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.size.0, self.size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().with_context(context)?;
        writer
            .write_image_data(&self.pixels)
            .with_context(context)?;
        writer.finish().with_context(context)
    }
}
