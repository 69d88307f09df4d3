//! `tunnelbench-fuzz`: a fuzzing campaign over scenario or mesh inputs. A supervised child
//! process reads the inputs, so a panic, a hang (the per-input time limit) or an allocation over
//! the bound ends no campaign unseen: the input is re-made from its (seed, index) and saved to
//! a file that `tunnelbench-fuzz replay` reads back.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context;
use cap::Cap;
use clap::{Args, Parser, Subcommand};
use fuzz::target::{self, Verdict};
use fuzz::{Input, Target, input_rng, mesh, yaml};

#[global_allocator]
static ALLOC: Cap<std::alloc::System> = Cap::new(std::alloc::System, usize::MAX);

#[derive(Parser)]
#[command(
    name = "tunnelbench-fuzz",
    about = "Fuzz the scenario and mesh readers (stable Rust, supervised)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a campaign: N inputs made from (seed, index), each read under a time and memory bound.
    Run(RunArgs),
    /// Read one saved input in this process and print its verdict.
    Replay {
        /// Which reader.
        #[arg(long, value_enum)]
        target: Target,
        /// Allocation bound [MiB], as in the campaign: over it, the process aborts as it did.
        #[arg(long, default_value_t = 512)]
        memory_limit_mib: usize,
        /// The input file (its extension picks the mesh format).
        file: PathBuf,
    },
    /// (internal) The supervised reader.
    #[command(hide = true)]
    Worker(WorkerArgs),
}

#[derive(Args, Clone)]
struct Common {
    /// Which reader to fuzz.
    #[arg(long, value_enum)]
    target: Target,
    /// Campaign seed: input i is made from (seed, i) alone.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder of valid scenario YAML that scenario inputs mutate.
    #[arg(long, default_value = "scenarios")]
    corpus: PathBuf,
    /// Allocation bound per input [MiB]: reading one input may hold no more than this.
    #[arg(long, default_value_t = 512)]
    memory_limit_mib: usize,
    /// (testing the supervisor) make input i fail on purpose: panic@i, hang@i, alloc@i, stack@i.
    #[arg(long, hide = true)]
    inject: Option<String>,
}

#[derive(Args)]
struct RunArgs {
    #[command(flatten)]
    common: Common,
    /// How many inputs.
    #[arg(long, default_value_t = 1_000_000)]
    inputs: u64,
    /// Per-input time limit [ms]: an input that takes longer is a hang.
    #[arg(long, default_value_t = 2000)]
    time_limit_ms: u64,
    /// Where failing inputs are saved.
    #[arg(long, default_value = "fuzz-failures")]
    out: PathBuf,
}

#[derive(Args)]
struct WorkerArgs {
    #[command(flatten)]
    common: Common,
    #[arg(long)]
    from: u64,
    #[arg(long)]
    to: u64,
}

fn main() {
    let cli = Cli::parse();
    let code = match cli.cmd {
        Cmd::Run(a) => run(&a),
        Cmd::Replay {
            target,
            memory_limit_mib,
            file,
        } => replay(target, memory_limit_mib, &file),
        Cmd::Worker(a) => worker(&a),
    };
    match code {
        Ok(c) => std::process::exit(c),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(2);
        }
    }
}

fn make_input(c: &Common, corpus: Option<&yaml::Corpus>, index: u64) -> Input {
    let mut rng = input_rng(c.seed, index);
    match (c.target, corpus) {
        (Target::Scenario, Some(corpus)) => yaml::input(corpus, &mut rng),
        _ => mesh::input(&mut rng),
    }
}

fn load_corpus(c: &Common) -> anyhow::Result<Option<yaml::Corpus>> {
    Ok(match c.target {
        Target::Scenario => Some(yaml::Corpus::from_dir(&c.corpus)?),
        Target::Mesh => None,
    })
}

/// Accepted and refused counts of one mutation class, with one refusal's error line.
#[derive(Default, Debug, Clone)]
struct ClassTally {
    accepted: u64,
    refused: u64,
    sample: Option<String>,
}

type Tallies = BTreeMap<String, ClassTally>;

/// Count one "V" line: `["a", class]` or `["r", class, sample or null]`.
fn tally(into: &mut Tallies, json: &str) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(json) else {
        return;
    };
    let class = v[1].as_str().unwrap_or("none").to_string();
    let e = into.entry(class).or_default();
    if v[0] == "a" {
        e.accepted += 1;
    } else {
        e.refused += 1;
        if e.sample.is_none() {
            e.sample = v[2].as_str().map(str::to_string);
        }
    }
}

/// Parse `kind@index`.
fn injected(c: &Common) -> Option<(String, u64)> {
    let s = c.inject.as_deref()?;
    let (k, i) = s.split_once('@')?;
    Some((k.to_string(), i.parse().ok()?))
}

#[allow(clippy::unwrap_used)] // the injected failures are on purpose
fn inject(kind: &str, over_bound: usize) {
    match kind {
        "panic" => panic!("injected panic"),
        "hang" => loop {
            std::thread::sleep(Duration::from_secs(1));
        },
        "alloc" => {
            // Just over the campaign's bound (which the system would grant): only the cap
            // refuses it.
            let v = vec![1u8; over_bound];
            std::hint::black_box(v);
        }
        "stack" => {
            fn deep(n: u64) -> u64 {
                let pad = std::hint::black_box([n; 64]);
                if n == 0 { pad[0] } else { deep(n - 1) + pad[1] }
            }
            std::hint::black_box(deep(u64::MAX));
        }
        _ => {}
    }
}

/// The supervised reader: inputs `from..to`, one line per event on stdout.
fn worker(a: &WorkerArgs) -> anyhow::Result<i32> {
    let c = &a.common;
    let corpus = load_corpus(c)?;
    let inject_at = injected(c);
    std::panic::set_hook(Box::new(|_| {}));
    let bound = c.memory_limit_mib.saturating_mul(1 << 20);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut sampled = std::collections::HashSet::new();
    for i in a.from..a.to {
        writeln!(out, "G {i}")?;
        out.flush()?;
        let input = match std::panic::catch_unwind(|| make_input(c, corpus.as_ref(), i)) {
            Ok(input) => input,
            Err(payload) => {
                let why = format!(
                    "panic while making the input (a fuzzer bug): {}",
                    panic_text(&*payload)
                );
                writeln!(out, "F {i} {}", serde_json::Value::String(why))?;
                continue;
            }
        };
        writeln!(out, "S {i}")?;
        out.flush()?;
        let class = input.mutations.first().copied().unwrap_or("none");
        let _ = ALLOC.set_limit(ALLOC.allocated().saturating_add(bound));
        let verdict = std::panic::catch_unwind(|| {
            if let Some((k, at)) = &inject_at
                && *at == i
            {
                inject(k, bound + (16 << 20));
            }
            target::judge(c.target, &input)
        });
        let _ = ALLOC.set_limit(usize::MAX);
        match verdict {
            Ok(Verdict::Accepted) => writeln!(out, "V {}", serde_json::json!(["a", class]))?,
            Ok(Verdict::Refused(line)) => {
                // One refusal line per class and worker is enough for the report.
                let sample = sampled.insert(class).then_some(line);
                writeln!(out, "V {}", serde_json::json!(["r", class, sample]))?;
            }
            Ok(Verdict::Failure(why)) => {
                writeln!(out, "F {i} {}", serde_json::Value::String(why))?;
            }
            Err(payload) => {
                let why = format!("panic: {}", panic_text(&*payload));
                writeln!(out, "F {i} {}", serde_json::Value::String(why))?;
            }
        }
    }
    writeln!(out, "E")?;
    out.flush()?;
    Ok(0)
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// One failing input, re-made and saved.
struct Failure {
    index: u64,
    why: String,
    file: PathBuf,
}

fn save_failure(
    r: &RunArgs,
    corpus: Option<&yaml::Corpus>,
    index: u64,
    why: &str,
) -> anyhow::Result<Failure> {
    let input = make_input(&r.common, corpus, index);
    std::fs::create_dir_all(&r.out).with_context(|| format!("creating {}", r.out.display()))?;
    let stem = format!(
        "{}-seed{}-input{index}",
        r.common.target.name(),
        r.common.seed
    );
    let file = r.out.join(format!("{stem}.{}", input.ext));
    std::fs::write(&file, &input.bytes).with_context(|| format!("writing {}", file.display()))?;
    let note = format!(
        "{why}\nmutations: {:?}\nreplay: tunnelbench-fuzz replay --target {} {}\n",
        input.mutations,
        r.common.target.name(),
        file.display()
    );
    let note_file = r.out.join(format!("{stem}.txt"));
    std::fs::write(&note_file, note).with_context(|| format!("writing {}", note_file.display()))?;
    Ok(Failure {
        index,
        why: why.to_string(),
        file,
    })
}

fn spawn_worker(r: &RunArgs, from: u64) -> anyhow::Result<Child> {
    let exe = std::env::current_exe().context("finding this program")?;
    let c = &r.common;
    let mut cmd = Command::new(exe);
    cmd.arg("worker")
        .args(["--target", c.target.name()])
        .args(["--seed", &c.seed.to_string()])
        .arg("--corpus")
        .arg(&c.corpus)
        .args(["--memory-limit-mib", &c.memory_limit_mib.to_string()])
        .args(["--from", &from.to_string(), "--to", &r.inputs.to_string()]);
    if let Some(i) = &c.inject {
        cmd.args(["--inject", i]);
    }
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting the fuzz worker")
}

/// Why a worker died, from its exit status and the end of its stderr.
fn death_reason(status: Option<std::process::ExitStatus>, stderr: &str) -> String {
    let line = |pat: &str| {
        stderr
            .lines()
            .find(|l| l.contains(pat))
            .unwrap_or("")
            .trim()
    };
    let tail = stderr
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    if stderr.contains("memory allocation of") {
        format!(
            "allocation over the bound: {}",
            line("memory allocation of")
        )
    } else if stderr.contains("overflowed its stack") {
        format!("stack overflow: {}", line("overflowed its stack"))
    } else {
        format!(
            "the reader died ({}): {tail}",
            status.map_or("no status".into(), |s| s.to_string())
        )
    }
}

fn run(r: &RunArgs) -> anyhow::Result<i32> {
    let corpus = load_corpus(&r.common)?;
    if let Some(c) = &corpus {
        eprintln!(
            "corpus: {} seed documents from {}",
            c.len(),
            r.common.corpus.display()
        );
    }
    let limit = Duration::from_millis(r.time_limit_ms);
    let t0 = Instant::now();
    let mut next = 0u64;
    let mut done = 0u64;
    let mut restarts = 0u64;
    let mut failures: Vec<Failure> = Vec::new();
    let mut tallies = Tallies::new();
    let mut last_report = Instant::now();
    while next < r.inputs {
        let mut child = spawn_worker(r, next)?;
        let (tx, rx) = mpsc::channel::<String>();
        let stdout = child.stdout.take().context("the worker's stdout")?;
        let mut stderr = child.stderr.take().context("the worker's stderr")?;
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let err_thread = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        let mut current: Option<u64> = None;
        // True between "G" and "S": the input is being made, not read.
        let mut making = false;
        let mut finished = false;
        let mut died: Option<String> = None;
        loop {
            match rx.recv_timeout(limit) {
                Ok(line) => {
                    let (tag, rest) = line.split_once(' ').unwrap_or((line.as_str(), ""));
                    match tag {
                        "G" => {
                            current = rest.parse().ok();
                            making = true;
                        }
                        "S" => making = false,
                        "F" => {
                            done += 1;
                            let (i, why) = rest.split_once(' ').unwrap_or((rest, ""));
                            let why: String =
                                serde_json::from_str(why).unwrap_or_else(|_| why.to_string());
                            if let Ok(i) = i.parse() {
                                failures.push(save_failure(r, corpus.as_ref(), i, &why)?);
                            }
                        }
                        "V" => {
                            done += 1;
                            tally(&mut tallies, rest);
                        }
                        "E" => finished = true,
                        _ => {}
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    let _ = child.kill();
                    died = Some(format!("hang: no verdict within {} ms", r.time_limit_ms));
                    break;
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if last_report.elapsed() > Duration::from_secs(5) {
                last_report = Instant::now();
                eprintln!(
                    "{}: {done}/{} inputs, {:.0}/s, {} failures",
                    r.common.target.name(),
                    r.inputs,
                    done as f64 / t0.elapsed().as_secs_f64(),
                    failures.len()
                );
            }
        }
        let status = child.wait().ok();
        let stderr = err_thread.join().unwrap_or_default();
        if finished {
            break;
        }
        let Some(at) = current else {
            anyhow::bail!(
                "the fuzz worker stopped before its first input: {}",
                death_reason(status, &stderr)
            );
        };
        let reason = died.unwrap_or_else(|| death_reason(status, &stderr));
        let why = if making {
            format!("while making the input (a fuzzer bug): {reason}")
        } else {
            reason
        };
        failures.push(save_failure(r, corpus.as_ref(), at, &why)?);
        done += 1;
        next = at + 1;
        restarts += 1;
    }
    let wall = t0.elapsed().as_secs_f64();
    print_report(r, done, wall, restarts, &failures, &tallies);
    Ok(i32::from(!failures.is_empty()))
}

fn print_report(
    r: &RunArgs,
    done: u64,
    wall: f64,
    restarts: u64,
    failures: &[Failure],
    t: &Tallies,
) {
    let accepted: u64 = t.values().map(|c| c.accepted).sum();
    let refused: u64 = t.values().map(|c| c.refused).sum();
    println!(
        "{} campaign, seed {}: {done} inputs in {wall:.1} s ({:.0} inputs/s): {accepted} accepted, {refused} refused with a located error, {} failures ({restarts} reader restarts); time limit {} ms, allocation bound {} MiB",
        r.common.target.name(),
        r.common.seed,
        done as f64 / wall.max(1e-9),
        failures.len(),
        r.time_limit_ms,
        r.common.memory_limit_mib
    );
    println!();
    println!("| first mutation | accepted | refused | one refusal |");
    println!("|---|---|---|---|");
    for (k, c) in t {
        println!(
            "| {k} | {} | {} | {} |",
            c.accepted,
            c.refused,
            c.sample.as_deref().unwrap_or("").replace('|', "\\|")
        );
    }
    for f in failures {
        println!(
            "FAILED input {}: {} (saved as {})",
            f.index,
            f.why,
            f.file.display()
        );
    }
}

fn replay(target: Target, memory_limit_mib: usize, file: &Path) -> anyhow::Result<i32> {
    let bytes = std::fs::read(file).with_context(|| format!("reading {}", file.display()))?;
    let ext = match file.extension().and_then(|e| e.to_str()) {
        Some("obj") => "obj",
        Some("stl") => "stl",
        Some("ply") => "ply",
        _ => "yaml",
    };
    let input = Input {
        bytes,
        ext,
        mutations: vec![],
    };
    let t = Instant::now();
    let _ = ALLOC.set_limit(
        ALLOC
            .allocated()
            .saturating_add(memory_limit_mib.saturating_mul(1 << 20)),
    );
    let v = target::judge(target, &input);
    let _ = ALLOC.set_limit(usize::MAX);
    println!("{v:?} ({:.1} ms)", t.elapsed().as_secs_f64() * 1e3);
    Ok(i32::from(matches!(v, Verdict::Failure(_))))
}
