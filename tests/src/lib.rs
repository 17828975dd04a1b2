//! Helpers of the end-to-end tests: find the stack's binaries, start them with a unique service prefix
//! per test, and make sure every process a test started is gone when the test ends (even on panic).
//!
//! The binaries come from the target folder the tests run from (`target/release/` beside `deps/`);
//! `tools/test.sh` builds them first (`cargo build --release --bins`).

use ipc_types::summary::{AutopilotSummary, PlantSummary};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The folder holding the stack's binaries: the profile folder this test executable was built in.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    // target/<profile>/deps/<test-binary>
    exe.parent()
        .and_then(|d| d.parent())
        .expect("test binary lives in <profile>/deps")
        .to_path_buf()
}

/// Path of binary `name`, with a clear message when it has not been built.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.exists(),
        "{} not found: build the binaries first (tools/test.sh does: cargo build --release --bins)",
        p.display()
    );
    p
}

/// A unique service prefix for this test and process.
pub fn prefix(tag: &str) -> String {
    format!("e2e{}-{tag}", std::process::id())
}

/// A fresh output folder for this test.
pub fn out_dir(tag: &str) -> PathBuf {
    let d = bin_dir()
        .join("e2e-tmp")
        .join(format!("{}-{}", tag, std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create output folder");
    d
}

/// The processes one test started. Dropping it SIGKILLs whatever is still running.
pub struct Processes {
    children: Vec<(String, Child)>,
}

impl Default for Processes {
    fn default() -> Self {
        Self::new()
    }
}

impl Processes {
    pub fn new() -> Self {
        Self { children: Vec::new() }
    }

    /// Starts `cmd` as `name`, stdout and stderr to `<dir>/<name>.log`. Returns its index.
    pub fn start(&mut self, name: &str, mut cmd: Command, dir: &Path) -> usize {
        let log = std::fs::File::create(dir.join(format!("{name}.log"))).expect("log file");
        let err = log.try_clone().expect("log file");
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::from(log))
            .stderr(Stdio::from(err))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        self.children.push((name.to_string(), child));
        self.children.len() - 1
    }

    /// Process id of process `i`.
    pub fn pid(&self, i: usize) -> u32 {
        self.children[i].1.id()
    }

    /// Sends `sig` to process `i`.
    pub fn signal(&self, i: usize, sig: i32) {
        // SAFETY: plain kill(2) on a child we started and have not reaped.
        unsafe { libc::kill(self.children[i].1.id() as i32, sig) };
    }

    /// Exit status of process `i` if it has ended.
    pub fn try_status(&mut self, i: usize) -> Option<ExitStatus> {
        self.children[i].1.try_wait().expect("try_wait")
    }

    /// Waits for process `i` to end, at most `limit` (a guard against a hung test, not a timing check).
    pub fn wait(&mut self, i: usize, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(s) = self.try_status(i) {
                return s;
            }
            assert!(
                start.elapsed() < limit,
                "{} still running after {:?}",
                self.children[i].0,
                limit
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for every process to end, at most `limit` in total.
    pub fn wait_all(&mut self, limit: Duration) -> Vec<(String, ExitStatus)> {
        let start = Instant::now();
        let mut out = Vec::new();
        for i in 0..self.children.len() {
            let left = limit.saturating_sub(start.elapsed()).max(Duration::from_millis(1));
            let s = self.wait(i, left);
            out.push((self.children[i].0.clone(), s));
        }
        out
    }
}

impl Drop for Processes {
    fn drop(&mut self) {
        for (_, c) in &mut self.children {
            if c.try_wait().ok().flatten().is_none() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

/// Reads a JSON file the processes wrote (for files without a typed schema: health.json).
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Reads a summary the processes wrote, by its type (`ipc_types::summary`).
pub fn read_summary<T: for<'de> serde::Deserialize<'de>>(path: &Path) -> T {
    ipc_types::summary::read(path).unwrap_or_else(|e| panic!("{e}"))
}

/// The plant's summary of a run folder.
pub fn plant_summary(dir: &Path) -> PlantSummary {
    read_summary(&dir.join("plant-summary.json"))
}

/// Autopilot `i`'s summary of a run folder.
pub fn autopilot_summary(dir: &Path, i: usize) -> AutopilotSummary {
    read_summary(&dir.join(format!("ap{i}-summary.json")))
}

/// `tools/run.sh ARGS --bin-dir <the test binaries>` (tests cannot build from inside cargo), started in
/// its own process group (so a test can send a signal to the whole group, as a terminal's Ctrl-C does),
/// standard error to `stderr_log`.
pub fn spawn_run_sh(args: &[&std::ffi::OsStr], stderr_log: &Path) -> Child {
    use std::os::unix::process::CommandExt;
    let log = std::fs::File::create(stderr_log).expect("run.sh log");
    let mut cmd = Command::new(root().join("tools/run.sh"));
    cmd.args(args)
        .arg("--bin-dir")
        .arg(bin_dir())
        .stdin(Stdio::null())
        .stdout(Stdio::from(log.try_clone().expect("log")))
        .stderr(Stdio::from(log))
        .process_group(0);
    // run.sh as a terminal starts it: SIGINT and SIGTERM at their default. A harness started as a
    // background job of a non-interactive shell (`.ci/run &`) inherits SIGINT ignored, and a shell
    // that starts with a signal ignored cannot trap it (POSIX), so run.sh would not see the Ctrl-C
    // the interrupt tests send.
    // SAFETY: between fork and exec only signal(2), which is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        });
    }
    cmd.spawn().expect("start tools/run.sh")
}

/// Waits until `cond` holds, at most `limit` (a guard against a hung test, not a timing check).
pub fn wait_until(what: &str, limit: Duration, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "{what}: not after {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Lines of a text file (0 if it does not exist yet).
pub fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map(|t| t.lines().count()).unwrap_or(0)
}

/// The pid run.sh started the process `name` with (its `pids.tsv`).
pub fn run_pid(dir: &Path, name: &str) -> Option<i32> {
    let text = std::fs::read_to_string(dir.join("pids.tsv")).ok()?;
    text.lines()
        .filter_map(|l| l.split_once('\t'))
        .find(|(n, _)| *n == name)
        .and_then(|(_, p)| p.trim().parse().ok())
}

/// The iceoryx2 services and nodes of run `prefix` still registered (quietly: iceoryx2 warns that this
/// test process has no config file).
pub fn registered(prefix: &str) -> (Vec<String>, Vec<String>) {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    ipc_types::services::registered(prefix)
}

/// pyulog's reading of ULog `files` (the independent reader; `tools/tests/pyulog_summary.py` prints
/// `{path: {topics: {name: {count, fields, t0_us, t1_us, increasing, last, max}}, info, params,
/// dropouts_ms, messages, corrupt}}`). pyulog is installed by tools/test.sh.
pub fn pyulog(files: &[PathBuf]) -> serde_json::Value {
    let out = Command::new("python3")
        .arg(root().join("tools/tests/pyulog_summary.py"))
        .args(files)
        .output()
        .expect("run python3");
    assert!(
        out.status.success(),
        "pyulog failed ({}; tools/test.sh installs it: python3 -m pip install pyulog):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("pyulog_summary.py prints JSON")
}

/// True if process `pid` exists.
pub fn alive(pid: i32) -> bool {
    // SAFETY: kill with signal 0 only checks the process exists.
    unsafe { libc::kill(pid, 0) == 0 }
}

/// Starts `planner solve --flight --publish PREFIX` on `scenario` and waits until it has written the
/// plan (it then stays up serving it). Panics with the planner's output if it exits instead.
pub fn start_planner(ps: &mut Processes, scenario: &Path, prefix: &str, dir: &Path) -> usize {
    let mut cmd = Command::new(bin("planner"));
    cmd.args(["solve", "--flight", "--json", "--publish", prefix, "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(dir.join("plan.json"));
    let i = ps.start("planner", cmd, dir);
    let start = Instant::now();
    while !dir.join("plan.json").exists() {
        if let Some(s) = ps.try_status(i) {
            let log = std::fs::read_to_string(dir.join("planner.log")).unwrap_or_default();
            panic!("planner exited ({s}) without a plan:\n{log}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "planner has not written a plan after 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    i
}

/// The paper10 plan (`planner solve --flight`), solved once per test process and shared by the tests that
/// only need a plan to fly (the end-to-end paper10 test runs the planner process itself).
pub fn paper10_plan() -> PathBuf {
    static PLAN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PLAN.get_or_init(|| {
        let dir = out_dir("paper10-plan");
        let path = dir.join("plan.json");
        let out = Command::new(bin("planner"))
            .args(["solve", "--flight", "--json", "--scenario"])
            .arg(root().join("planner/scenarios/paper10.toml"))
            .arg("--out")
            .arg(&path)
            .output()
            .expect("run planner");
        assert!(
            out.status.success() && path.exists(),
            "planner solve failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        path
    })
    .clone()
}

/// Starts `plan-serve` publishing `plan` on `prefix` (it serves until SIGTERM); returns its index.
pub fn start_plan_serve(ps: &mut Processes, plan: &Path, prefix: &str, dir: &Path) -> usize {
    let mut cmd = Command::new(bin("plan-serve"));
    cmd.arg("--plan").arg(plan).args(["--prefix", prefix]);
    ps.start("planner", cmd, dir)
}

/// Starts `status-monitor` for a run of `n` airframes; it writes `dir/health.json` on SIGTERM.
pub fn start_monitor(ps: &mut Processes, n: usize, prefix: &str, dir: &Path) -> usize {
    let mut cmd = Command::new(bin("status-monitor"));
    cmd.args(["--prefix", prefix, "--airframes", &n.to_string(), "--out"])
        .arg(dir);
    ps.start("monitor", cmd, dir)
}

/// Starts the plant and `n` autopilots in `mode` with `extra` plant arguments; returns the plant's index.
pub fn start_stack(ps: &mut Processes, n: usize, prefix: &str, mode: &str, dir: &Path, extra: &[&str]) -> usize {
    let mut plant = Command::new(bin("plant"));
    plant
        .args([
            "--prefix",
            prefix,
            "--airframes",
            &n.to_string(),
            "--mode",
            mode,
            "--out",
        ])
        .arg(dir)
        .args(extra);
    let p = ps.start("plant", plant, dir);
    for i in 0..n {
        let mut ap = Command::new(bin("autopilot"));
        ap.args([
            "--prefix",
            prefix,
            "--airframes",
            &n.to_string(),
            "--airframe",
            &i.to_string(),
            "--mode",
            mode,
            "--out",
        ])
        .arg(dir);
        ps.start(&format!("ap{i}"), ap, dir);
    }
    p
}

/// `tools/run.sh ARGS --bin-dir <the test binaries>` (tests cannot build from inside cargo).
pub fn run_sh(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(root().join("tools/run.sh"))
        .args(args)
        .arg("--bin-dir")
        .arg(bin_dir())
        .output()
        .expect("run tools/run.sh")
}

/// Starts `n` autopilots of `prefix` in `mode` (output in `dir`, `extra` arguments each); returns the
/// index of the first.
pub fn start_autopilots(ps: &mut Processes, n: usize, prefix: &str, mode: &str, dir: &Path, extra: &[&str]) -> usize {
    let mut first = None;
    for i in 0..n {
        let mut ap = Command::new(bin("autopilot"));
        ap.args([
            "--prefix",
            prefix,
            "--airframes",
            &n.to_string(),
            "--airframe",
            &i.to_string(),
        ])
        .args(["--mode", mode, "--out"])
        .arg(dir)
        .args(extra);
        let k = ps.start(&format!("ap{i}"), ap, dir);
        first.get_or_insert(k);
    }
    first.expect("at least one autopilot")
}

/// Starts the emulator's MAVLink mode (`plant mavlink-sim`) flying `plan` on free loopback ports, with
/// `extra` arguments, and waits until it listens; returns its index and base port.
pub fn start_mavlink_sim(ps: &mut Processes, plan: &Path, mode: &str, dir: &Path, extra: &[&str]) -> (usize, u16) {
    let port_file = dir.join("mavlink-sim.port");
    let mut sim = Command::new(bin("plant"));
    sim.args(["mavlink-sim", "--mode", mode, "--base-port", "0", "--plan"])
        .arg(plan)
        .arg("--port-file")
        .arg(&port_file)
        .arg("--out")
        .arg(dir)
        .args(extra);
    let i = ps.start("mavlink-sim", sim, dir);
    let start = Instant::now();
    loop {
        if let Some(p) = std::fs::read_to_string(&port_file)
            .ok()
            .and_then(|t| t.trim().parse().ok())
        {
            return (i, p);
        }
        if let Some(s) = ps.try_status(i) {
            let log = std::fs::read_to_string(dir.join("mavlink-sim.log")).unwrap_or_default();
            panic!("plant mavlink-sim exited ({s}) before listening:\n{log}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "plant mavlink-sim does not listen"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Starts `mavlink-bridge` for `n` airframes of `prefix` in `mode` against a simulator on loopback at
/// `port_base` + i, with `extra` arguments; returns its index.
pub fn start_bridge(
    ps: &mut Processes,
    n: usize,
    prefix: &str,
    mode: &str,
    port_base: u16,
    dir: &Path,
    extra: &[&str],
) -> usize {
    let mut b = Command::new(bin("mavlink-bridge"));
    b.args(["--prefix", prefix, "--airframes", &n.to_string(), "--mode", mode])
        .args(["--sim-port-base", &port_base.to_string(), "--out"])
        .arg(dir)
        .args(extra);
    ps.start("bridge", b, dir)
}
