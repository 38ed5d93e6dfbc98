//! Thin entry point: parse, run, print errors with context and exit 1.

use anyhow::Context;
use clap::Parser;
use cumulearn::bench::compare;
use cumulearn::cli::{BenchArgs, Cli, Command, PlotArgs, ReproduceArgs, SessionArgs, TrainArgs};
use cumulearn::config::Config;
use cumulearn::output;
use cumulearn::train::{resume, train, Outcome, TrainOptions};
use std::path::PathBuf;

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {}", chain(&e));
        std::process::exit(1);
    }
}

/// The error and its causes, each cause left out where the message before already says it
/// (our errors quote the OS error they wrap).
fn chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !out.contains(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
    }
    out
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => {
            let config = Config::load(args.config.as_deref(), &args.overrides())?;
            run_train(config, &args, default_run_dir()).map(drop)
        }
        Command::Sweep(args) => {
            let config = Config::load(args.config.as_deref(), &args.overrides())?;
            if config.sweep.axes.is_empty() {
                anyhow::bail!("sweep: the config has no [sweep.axes] table (e.g. \"learning.Re\" = [5.0, 15.0, 30.0])");
            }
            run_train(config, &args, default_run_dir()).map(drop)
        }
        Command::Reproduce(args) => run_reproduce(args),
        Command::Resume(args) => {
            let opts = options(args.run_dir.clone(), &args.session);
            let outcome = resume(args.trials, &opts).with_context(|| format!("resuming {}", args.run_dir.display()))?;
            print_outcome(&outcome, &args.run_dir);
            Ok(())
        }
        Command::Bench(args) => run_bench(args),
        Command::Merge { dirs, out, force } => {
            let summary = cumulearn::merge::merge(&dirs, &out, force, Some(&command_line()))
                .with_context(|| format!("merging into {}", out.display()))?;
            eprintln!("{} worlds from {} runs", summary.worlds, dirs.len());
            println!("{}", cumulearn::report::markdown(&summary));
            println!("results in {}; figures: cumulearn plot {}", out.display(), out.display());
            Ok(())
        }
        Command::Plot(args) => run_plot(args),
        Command::Report { dirs } => {
            for dir in dirs {
                let summary = cumulearn::report::load(&dir)?;
                println!(
                    "{}: {} worlds, {} trials, {} ({:.0} s)\n",
                    dir.display(),
                    summary.worlds,
                    summary.trials,
                    summary.backend,
                    summary.wall_seconds
                );
                println!("{}", cumulearn::report::markdown(&summary));
            }
            Ok(())
        }
    }
}

fn run_plot(args: PlotArgs) -> anyhow::Result<()> {
    let out = args.out.unwrap_or_else(|| args.run_dir.clone());
    for path in cumulearn::plot::plot(&args.run_dir, &out, args.smooth as usize)? {
        println!("{}", path.display());
    }
    Ok(())
}

fn run_reproduce(args: ReproduceArgs) -> anyhow::Result<()> {
    if args.run.config.is_some() {
        anyhow::bail!("reproduce takes no --config: it runs the experiment's own; use --set to change it");
    }
    let text = cumulearn::experiments::config_text(&args.name).expect("clap checked the name");
    let sets =
        args.run.overrides().iter().map(|a| cumulearn::config::parse_override(a)).collect::<Result<Vec<_>, _>>()?;
    let config = Config::layered(Some((text, &format!("configs/{}.toml", args.name))), &sets)?;
    let out = args.run.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&args.name));
    if let Outcome::Stopped { .. } = run_train(config, &args.run, out.clone())? {
        return Ok(());
    }
    // The figures, smoothed over 5 blocks (2,500 trials) as in results/.
    for path in cumulearn::plot::plot(&out, &out, 5)? {
        println!("{}", path.display());
    }
    Ok(())
}

fn options(out: PathBuf, s: &SessionArgs) -> TrainOptions {
    TrainOptions {
        progress: !s.quiet,
        until: s.until,
        checkpoint_every: s.checkpoint_every,
        command: Some(command_line()),
        gpu_kernel: s.gpu_kernel,
        ..TrainOptions::new(out, s.backend)
    }
}

/// This process's command line as a shell would take it back (program name `cumulearn`).
fn command_line() -> String {
    let quote = |a: String| {
        let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c));
        if plain {
            a
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        }
    };
    std::iter::once("cumulearn".to_string())
        .chain(std::env::args_os().skip(1).map(|a| quote(a.to_string_lossy().into_owned())))
        .collect::<Vec<_>>()
        .join(" ")
}

fn run_train(config: Config, args: &TrainArgs, default_out: PathBuf) -> anyhow::Result<Outcome> {
    let out = args.out.clone().unwrap_or(default_out);
    let opts = TrainOptions { force: args.force, ..options(out.clone(), &args.session) };
    let outcome = train(&config, &opts).with_context(|| format!("training into {}", out.display()))?;
    print_outcome(&outcome, &out);
    Ok(outcome)
}

fn print_outcome(outcome: &Outcome, out: &std::path::Path) {
    let summary = match outcome {
        Outcome::Stopped { trials } => {
            eprintln!("stopped at {trials} trials; `cumulearn resume {}` continues (on the same backend kind unless --backend)", out.display());
            return;
        }
        Outcome::Finished(summary) => summary,
    };
    eprintln!(
        "{} worlds, {} trials each, on {} in {:.1} s",
        summary.worlds, summary.trials, summary.backend, summary.wall_seconds
    );
    println!("condition\tfinal perf % (mean [95% CI])\tseeds reaching 50%");
    for g in &summary.conditions {
        let axes: String = g.axes.iter().map(|(k, v)| format!(" {k}={v}")).collect();
        let diverged = if g.seeds_diverged > 0 { format!("\t({} diverged)", g.seeds_diverged) } else { String::new() };
        println!("{}{axes}\t{}\t{}/{}{diverged}", g.condition, g.final_perf, g.seeds_reaching_50, g.seeds);
    }
    println!("results in {}; figures: cumulearn plot {}", out.display(), out.display());
}

fn default_run_dir() -> PathBuf {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from(format!("runs/train-{t}"))
}

fn run_bench(args: BenchArgs) -> anyhow::Result<()> {
    // The CSV is opened before any timing, so a bad path fails at once.
    let mut csv_out = match &args.out {
        Some(path) => {
            output::check_new_file(path, args.force)?;
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).with_context(|| format!("creating {}", parent.display()))?;
            }
            Some(csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?)
        }
        None => None,
    };
    let setups = compare::setups(&args.backend, &args.gpu_kernel);
    // Each batch size's rows are printed and written as soon as they are measured, so a run
    // stopped by a time limit keeps what it did.
    compare::interleaved(&setups, &args.worlds, args.steps, args.repeats, args.peak_gbps, |rows| {
        print!("{}", compare::table(rows));
        if let Some(w) = &mut csv_out {
            for r in rows {
                w.serialize(r)?;
            }
            w.flush()?;
        }
        Ok::<(), anyhow::Error>(())
    })?;
    Ok(())
}
