//! The demo's child processes: started with their stderr in a log file, stopped
//! with SIGTERM then SIGKILL, and killed when dropped so that no error path (nor a
//! panic) leaves one running.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

const SIGTERM: i32 = 15;

unsafe extern "C" {
    /// POSIX `kill(2)`; std links the C library already, so no crate is needed.
    fn kill(pid: i32, sig: i32) -> i32;
}

/// A running child process.
pub struct Child {
    name: &'static str,
    child: std::process::Child,
    log: PathBuf,
    status: Option<ExitStatus>,
}

impl Child {
    /// Starts `program args…`, stdout and stderr appended to `log`.
    pub fn spawn(name: &'static str, program: &Path, args: &[String], log: &Path) -> Result<Self> {
        let out = File::create(log).with_context(|| format!("creating {}", log.display()))?;
        let err = out
            .try_clone()
            .with_context(|| format!("opening {} twice", log.display()))?;
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .with_context(|| format!("starting {}", program.display()))?;
        Ok(Self {
            name,
            child,
            log: log.to_owned(),
            status: None,
        })
    }

    /// The exit status if the child has exited (reaped once, then remembered).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// The last `lines` lines of the child's log, for error messages.
    pub fn log_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        let tail = all[all.len().saturating_sub(lines)..].join("\n");
        format!("--- last lines of {} ---\n{tail}", self.log.display())
    }

    /// SIGTERM, then up to `grace` for the child to exit, then SIGKILL with a message.
    /// Returns the exit status.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Some(s) = self.exited() {
            return Some(s);
        }
        if let Ok(pid) = i32::try_from(self.child.id()) {
            // SAFETY: kill(2) has no memory effects; the pid is our own unreaped child,
            // so it cannot have been recycled for another process.
            unsafe {
                kill(pid, SIGTERM);
            }
        }
        let start = Instant::now();
        while start.elapsed() < grace {
            if let Some(s) = self.exited() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        eprintln!(
            "basepush demo: {} (pid {}) did not exit {:.1} s after SIGTERM; sending SIGKILL",
            self.name,
            self.child.id(),
            grace.as_secs_f64()
        );
        let _ = self.child.kill();
        self.status = self.child.wait().ok();
        self.status
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        if self.exited().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
