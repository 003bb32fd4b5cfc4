//! The fonts text is drawn with, embedded in the binary.
//!
//! plotters' `ab_glyph` text backend draws only fonts registered with it and never looks for
//! system fonts, so the figures come out the same on a bare CI machine as on a desktop.

use std::sync::OnceLock;

use anyhow::{anyhow, Result};
use plotters::style::{register_font, FontStyle};

/// The family every label uses.
pub(crate) const SANS: &str = "sans-serif";

/// Register the embedded fonts (once per process).
pub(crate) fn ensure_registered() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        // Ubuntu Light for prose-like labels, Hack where plotters asks for a monospace face.
        register_font(SANS, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT).is_ok()
            && register_font(
                "monospace",
                FontStyle::Normal,
                epaint_default_fonts::HACK_REGULAR,
            )
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the embedded fonts could not be loaded"))
    }
}
