//! Many lockstep runs at once: each a `supervisor run` process of its own, with its own
//! instance and CPU, so that runs cannot disturb each other and each result is what a user gets
//! by running that task file alone. Shared by `reproduce` and `sweep`.

use std::collections::VecDeque;
use std::path::Path;
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};

use crate::summary::Summary;

/// Run the task file `file` as a `supervisor run` process of `exe` on `cpu`; its summary.
/// `scratch` holds the summary file meanwhile.
pub fn run_task_file(exe: &Path, file: &Path, cpu: usize, scratch: &Path) -> Result<Summary> {
    let summary_path = scratch.join(format!(
        "{}.summary.json",
        file.file_stem().unwrap_or_default().to_string_lossy()
    ));
    let output = Command::new(exe)
        .arg("run")
        .arg(file)
        .args(["--quiet", "--cpu", &cpu.to_string(), "--summary"])
        .arg(&summary_path)
        .output()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    // 0: success, 1: the task failed — both are results. Anything else is not.
    if !matches!(output.status.code(), Some(0 | 1)) {
        bail!(
            "{} did not run ({}): {}",
            file.display(),
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let text = std::fs::read_to_string(&summary_path)
        .with_context(|| format!("no summary from the run of {}", file.display()))?;
    std::fs::remove_file(&summary_path).ok();
    serde_json::from_str(&text).with_context(|| format!("bad summary for {}", file.display()))
}

/// Run `work(item, cpu)` for every item, `jobs` at a time, each job on a CPU of its own (in
/// turn from the allowed ones). `done(index, item, result, seconds)` is called as each ends,
/// one at a time (for progress). The results come back in the items' order.
pub fn run_parallel<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    work: impl Fn(&T, usize) -> R + Sync,
    done: impl Fn(usize, &T, &R, f64) + Sync,
) -> Vec<R> {
    let cpus = runtime::rt::allowed_cpus();
    let jobs = jobs.clamp(1, items.len().max(1));
    let queue: Mutex<VecDeque<usize>> = Mutex::new((0..items.len()).collect());
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    let report = Mutex::new(());
    std::thread::scope(|scope| {
        for slot in 0..jobs {
            let (queue, results, report, work, done) = (&queue, &results, &report, &work, &done);
            let cpu = cpus[slot % cpus.len()];
            scope.spawn(move || loop {
                let Some(index) = queue.lock().expect("queue lock").pop_front() else {
                    break;
                };
                let started = Instant::now();
                let result = work(&items[index], cpu);
                {
                    let _one_at_a_time = report.lock().expect("report lock");
                    done(
                        index,
                        &items[index],
                        &result,
                        started.elapsed().as_secs_f64(),
                    );
                }
                results.lock().expect("results lock")[index] = Some(result);
            });
        }
    });
    results
        .into_inner()
        .expect("results")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// The number of jobs to run at once: `asked`, or one per allowed CPU.
pub fn jobs_or_cpus(asked: Option<usize>) -> usize {
    asked
        .unwrap_or_else(|| runtime::rt::allowed_cpus().len())
        .max(1)
}
