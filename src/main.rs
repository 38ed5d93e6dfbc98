//! Thin entry point: parse, run the command, print errors with context and exit 1.

use anyhow::Context;
use clap::Parser;
use cumulearn::backend::BackendKind;
use cumulearn::cli::{values, Cli, Command, RenderArgs, RunArgs, SessionArgs, SlurmCommand};
use cumulearn::commands::train::{resume, train, Outcome, TrainOptions};
use cumulearn::commands::{merge, plot, report};
use cumulearn::experiment::catalog;
use cumulearn::experiment::config::Config;
use cumulearn::experiment::resolved::Resolved;
use cumulearn::run_dir::dir::{command_line, default_run_dir};
use cumulearn::run_dir::provenance::{Given, Provenance};
use std::path::{Path, PathBuf};

fn main() {
    // Rust ignores SIGPIPE, so a print to a closed pipe (`report ... | head`) would panic; the
    // default ends the process quietly, as other Unix tools do. Nothing else here uses it.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to the default, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(Some(outcome)) => std::process::exit(status(&outcome)),
        Ok(None) => {}
        Err(e) => {
            eprintln!("error: {}", chain(&e));
            std::process::exit(1);
        }
    }
}

/// The exit status of a training command: 0, or signals::EXIT_STOPPED for a run stopped by a
/// signal (resume continues it).
fn status(outcome: &Outcome) -> i32 {
    match outcome {
        Outcome::Interrupted { .. } => cumulearn::commands::signals::EXIT_STOPPED,
        _ => 0,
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

/// Sizes the CPU thread pool to `--threads` (before any work starts; default: one per core).
fn set_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads: the thread pool")?;
    }
    Ok(())
}

/// From here on SIGTERM, SIGINT and SIGUSR1 stop a run cleanly (cumulearn::commands::signals).
fn take_signals(s: &SessionArgs) -> anyhow::Result<()> {
    cumulearn::commands::signals::install(std::time::Duration::from_secs_f64(s.grace))
        .context("taking SIGTERM, SIGINT and SIGUSR1")
}

/// Runs the command; a training command returns how its run ended.
fn run(cli: Cli) -> anyhow::Result<Option<Outcome>> {
    set_threads(cli.threads)?;
    match cli.command {
        Command::Train(args) => {
            let config = Config::load(args.config.as_deref(), &args.run.overrides())?;
            let given = args.config.as_deref().map(|p| Given::of_file(p, &args.run.overrides())).transpose()?;
            run_train(config, &args.run, default_run_dir(), None, given).map(Some)
        }
        Command::Sweep(args) => {
            let config = Config::load(args.config.as_deref(), &args.run.overrides())?;
            if config.sweep.axes.is_empty() {
                return Err(cumulearn::error::OptionsError::SweepWithoutAxes.into());
            }
            let given = args.config.as_deref().map(|p| Given::of_file(p, &args.run.overrides())).transpose()?;
            run_train(config, &args.run, default_run_dir(), None, given).map(Some)
        }
        Command::Reproduce(args) => {
            let config = catalog::config(&args.name, &args.run.overrides())?;
            let out = args.run.out.clone().unwrap_or_else(|| catalog::default_dir(&args.name));
            let given = catalog::config_text(&args.name)
                .map(|t| Given::new(&format!("configs/{}.toml", args.name), t, &args.run.overrides()));
            let backend = args.run.session.backend.map_or(catalog::BACKEND, Into::into);
            eprintln!("{}", catalog::backend_note(backend));
            let outcome = run_train(config, &args.run, out.clone(), Some(backend), given)?;
            if let Outcome::Finished(_) = outcome {
                // The figures, smoothed over 5 blocks (2,500 trials) as in results/.
                print_paths(plot::plot(&out, &out, 5)?);
            }
            Ok(Some(outcome))
        }
        Command::Resume(args) => {
            let opts = args.session.options(args.run_dir.clone());
            let outcome = resume(args.trials, &opts).with_context(|| format!("resuming {}", args.run_dir.display()))?;
            print_outcome(&outcome, &args.run_dir);
            Ok(Some(outcome))
        }
        Command::Bench(args) => {
            cumulearn::commands::bench::run(&args.options(), |table| print!("{table}"))?;
            Ok(None)
        }
        Command::Compare { a, b, family } => {
            match (family, a, b) {
                (Some(path), _, _) => print!("{}", cumulearn::commands::compare::family(&path)?),
                (None, Some(a), Some(b)) => print!("{}", cumulearn::commands::compare::compare(&a, &b)?),
                _ => unreachable!("clap requires both groups without --family"),
            }
            Ok(None)
        }
        Command::Check { adapter: true, .. } => {
            cumulearn::commands::check::print_adapter()?;
            Ok(None)
        }
        Command::Check { compiler: Some(csv), gpu_kernel, .. } => {
            print!(
                "{}",
                cumulearn::commands::compiler::run(&cumulearn::commands::compiler::options(values(&gpu_kernel), csv))?
                    .table()
            );
            Ok(None)
        }
        Command::Check { probes: true, .. } => {
            cumulearn::commands::check::probes::run()?;
            Ok(None)
        }
        Command::Check { quick, gpu_kernel, big, .. } => {
            let scale =
                if quick { cumulearn::commands::check::Scale::Quick } else { cumulearn::commands::check::Scale::Full };
            let report = cumulearn::commands::check::run(scale, &values(&gpu_kernel), big)?;
            if !report.passed() {
                let lines: Vec<String> = report.failures.iter().map(|f| f.line()).collect();
                anyhow::bail!("check failed:\n  {}", lines.join("\n  "));
            }
            println!("check passed");
            Ok(None)
        }
        Command::Merge { dirs, out, force, curves } => {
            let summary = merge::merge_with(&dirs, &out, force, Some(&command_line()), curves.map(Into::into))
                .with_context(|| format!("merging into {}", out.display()))?;
            eprintln!("{} worlds merged into {}", summary.worlds, out.display());
            println!("{}", report::markdown(&summary));
            println!("results in {}; figures: cumulearn plot {}", out.display(), out.display());
            Ok(None)
        }
        Command::Convert { dir, curves } => {
            let run = cumulearn::run_dir::RunDir::open(&dir)?;
            let done = run.convert_curves(curves.into())?;
            if done.from != done.to {
                run.record_command(&command_line(), true)?;
            }
            eprintln!("{done}");
            Ok(None)
        }
        Command::Plot(args) => {
            let out = args.out.clone().unwrap_or_else(|| args.run_dir.clone());
            print_paths(plot::plot_with(&args.run_dir, &out, &args.options())?);
            Ok(None)
        }
        Command::Render(args) => run_render(args).map(|_| None),
        Command::Report { dirs, top, by, all, trials } => {
            for dir in dirs {
                let run = cumulearn::run_dir::RunDir::read(&dir);
                let mut s = run.summary()?;
                if let Some((from, to)) = trials {
                    run.trap_over_trials(&mut s, from, to)?;
                    let table = report::trap_table(&s)
                        .unwrap_or_else(|| "(its curves predate the trap measures)\n".to_string());
                    println!(
                        "{}: trap measures over the test blocks at {from} to {to} trials\n\n{table}",
                        dir.display()
                    );
                    continue;
                }
                println!(
                    "{}: {} worlds, {} trials, {} ({:.0} s)\n",
                    dir.display(),
                    s.worlds,
                    s.trials,
                    s.backend,
                    s.wall_seconds
                );
                if let Some(p) = Provenance::load(&dir)? {
                    println!("provenance:\n{p}");
                }
                println!("{}", report::report(&s, top.map(|k| k as usize), by.into(), all));
            }
            Ok(None)
        }
        Command::Slurm(SlurmCommand::Submit(args)) => {
            let opts = args.options();
            let plan = cumulearn::commands::slurm::plan(&opts)?;
            for note in &plan.notes {
                eprintln!("note: {note}");
            }
            print!("{}", plan.submit()?);
            Ok(None)
        }
        Command::Slurm(SlurmCommand::Status { dir }) => {
            print!("{}", cumulearn::commands::slurm::status(&dir)?);
            Ok(None)
        }
    }
}

fn print_paths(paths: Vec<PathBuf>) {
    for path in paths {
        println!("{}", path.display());
    }
}

fn run_render(args: RenderArgs) -> anyhow::Result<()> {
    let opts = cumulearn::commands::render::RenderOptions {
        world: args.world(),
        trials: args.trials,
        first_trial: args.first_trial,
        noise: args.noise.into(),
        from_block: args.from_block,
        step: args.step,
        out: args.out.clone(),
        force: args.force,
    };
    let r = cumulearn::commands::render::render(&args.run_dir, &opts)
        .with_context(|| format!("rendering from {}", args.run_dir.display()))?;
    for (trials, traces) in &r.stages {
        for t in traces {
            eprintln!("after {trials} trials, trial {}: {} in {} steps", t.trial, t.outcome.name(), t.steps());
        }
    }
    println!("{}", r.out.display());
    Ok(())
}

/// Trains `config` with the run's flags; `backend`: the backend where --backend names none
/// (`None`: auto); `given`: the config file as given, for the run's provenance.
fn run_train(
    config: Config,
    args: &RunArgs,
    default_out: PathBuf,
    backend: Option<BackendKind>,
    given: Option<Given>,
) -> anyhow::Result<Outcome> {
    take_signals(&args.session)?;
    let mut opts = TrainOptions { given, ..args.options(default_out)? };
    opts.backend = opts.backend.or(backend);
    let into = || format!("training into {}", opts.out.display());
    let config = Resolved::new(&config, opts.shard).with_context(into)?;
    let outcome = train(&config, &opts).with_context(into)?;
    print_outcome(&outcome, &opts.out);
    Ok(outcome)
}

fn print_outcome(outcome: &Outcome, out: &Path) {
    match outcome {
        Outcome::Stopped { trials } => {
            eprintln!("stopped at {trials} trials; `cumulearn resume {}` continues (on the same backend kind unless --backend)", out.display());
        }
        Outcome::Interrupted { trials: 0, signal } => {
            eprintln!(
                "stopped by {} before the first test block, no checkpoint (exit status {}); run the command again, with --force",
                cumulearn::commands::signals::name(*signal),
                cumulearn::commands::signals::EXIT_STOPPED
            );
        }
        Outcome::Interrupted { trials, signal } => {
            eprintln!(
                "stopped by {} with a checkpoint at {trials} trials (exit status {}); `cumulearn resume {}` continues",
                cumulearn::commands::signals::name(*signal),
                cumulearn::commands::signals::EXIT_STOPPED,
                out.display()
            );
        }
        Outcome::Finished(s) => {
            eprintln!("{} worlds, {} trials each, on {} in {:.1} s", s.worlds, s.trials, s.backend, s.wall_seconds);
            print!("{}", report::outcome_table(s));
            println!("results in {}; figures: cumulearn plot {}", out.display(), out.display());
        }
    }
}
