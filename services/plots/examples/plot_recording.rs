//! Draw the figures of a recording, and export its CSV files beside them.
//!
//! `cargo run -p plots --example plot_recording -- RUN.mcap OUT_DIR`

use std::path::PathBuf;

use anyhow::{bail, Result};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [recording, out_dir] = args.as_slice() else {
        bail!("usage: plot_recording RUN.mcap OUT_DIR");
    };
    let out_dir = PathBuf::from(out_dir);
    let run = recorder::read_run(recording)?;
    let stem = recorder::recording_stem(std::path::Path::new(recording));
    for file in plots::plot_run(&run, &out_dir, &stem)? {
        println!("{}", file.display());
    }
    for file in recorder::export_csv(&run, &out_dir.join("csv"), &stem)? {
        println!("{}", file.display());
    }
    Ok(())
}
