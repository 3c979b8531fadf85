//! Which CPU the processes of one lock-step loop share.
//!
//! A distributed step is a chain of thread hand-overs, three per hop and nine per step: the
//! sender's step thread writes to a socket, the receiver's Zenoh I/O thread wakes its receive
//! worker, which wakes the receiver's step thread. Only one of them has work at a time. On one CPU each hand-over is a
//! context switch (a few µs). Spread over CPUs, most become the wake-up of an idle CPU, which
//! on a virtual machine is a halted vCPU woken by an interrupt: `perf sched timehist` of a
//! paper run on this project's 2-vCPU machine showed 25–90 µs between a wake-up and the wakee
//! running, where the same hand-over on the busy CPU took 5–10 µs. So the orchestrator starts
//! the participants of a local run on one CPU (`orchestrator run --loop-cpu`), as `taskset`
//! would, and a participant service runs each hosted run's participant on the CPU of the
//! run's sweep job (the Instantiate's `loop_slot`). Participants started by hand can be pinned
//! with `taskset` itself.

use std::str::FromStr;

/// The CPU choice for a loop's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoopCpu {
    /// The last CPU this process may use, if it may use two or more (none otherwise: with one
    /// CPU everything is on it already).
    #[default]
    Auto,
    /// Wherever the system schedules them.
    Off,
    /// This CPU.
    Cpu(usize),
}

impl FromStr for LoopCpu {
    type Err = String;

    fn from_str(s: &str) -> Result<LoopCpu, String> {
        match s {
            "auto" => Ok(LoopCpu::Auto),
            "off" => Ok(LoopCpu::Off),
            n => n
                .parse::<usize>()
                .map(LoopCpu::Cpu)
                .map_err(|_| format!("`{n}` is not `auto`, `off` or a CPU number")),
        }
    }
}

impl std::fmt::Display for LoopCpu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LoopCpu::Auto => write!(f, "auto"),
            LoopCpu::Off => write!(f, "off"),
            LoopCpu::Cpu(n) => write!(f, "{n}"),
        }
    }
}

/// Why a CPU choice cannot be honoured.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--loop-cpu {cpu}: this process may run on CPUs {allowed:?} only")]
pub struct CpuNotAllowed {
    pub cpu: usize,
    pub allowed: Vec<usize>,
}

/// The CPUs this process may run on, ascending (empty if the system does not say).
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity writes at most
    // size_of::<cpu_set_t>() bytes into it, and CPU_ISSET reads within it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

impl LoopCpu {
    /// The CPU to pin the loop to, among `allowed` (this process's CPUs).
    pub fn resolve_among(self, allowed: &[usize]) -> Result<Option<usize>, CpuNotAllowed> {
        match self {
            LoopCpu::Off => Ok(None),
            LoopCpu::Auto => Ok(allowed.last().copied().filter(|_| allowed.len() >= 2)),
            LoopCpu::Cpu(cpu) if allowed.contains(&cpu) => Ok(Some(cpu)),
            LoopCpu::Cpu(cpu) => Err(CpuNotAllowed {
                cpu,
                allowed: allowed.to_vec(),
            }),
        }
    }

    /// The CPU to pin the loop to, among this process's CPUs.
    pub fn resolve(self) -> Result<Option<usize>, CpuNotAllowed> {
        self.resolve_among(&allowed_cpus())
    }
}

/// The CPU [`LoopCpu::Auto`] picks here.
pub fn auto() -> Option<usize> {
    let allowed = allowed_cpus();
    allowed.last().copied().filter(|_| allowed.len() >= 2)
}

/// The CPU of a run that an Instantiate's `loop_slot` names, among `allowed` (0: none; with
/// fewer than two CPUs, none either).
pub fn slot_cpu_among(loop_slot: u32, allowed: &[usize]) -> Option<usize> {
    let slot = usize::try_from(loop_slot.checked_sub(1)?).ok()?;
    (allowed.len() >= 2).then(|| allowed[slot % allowed.len()])
}

/// Makes `command`'s process run on `cpu` only, from its first instruction (every thread it
/// starts inherits that), as `taskset -c cpu` does.
pub fn pin_command(command: &mut std::process::Command, cpu: usize) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec; it only fills a stack value
    // and makes one system call, both async-signal-safe, and allocates nothing.
    unsafe {
        command.pre_exec(move || {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_three_forms_and_refuses_others() {
        assert_eq!("auto".parse::<LoopCpu>(), Ok(LoopCpu::Auto));
        assert_eq!("off".parse::<LoopCpu>(), Ok(LoopCpu::Off));
        assert_eq!("3".parse::<LoopCpu>(), Ok(LoopCpu::Cpu(3)));
        assert!("-1".parse::<LoopCpu>().is_err());
        assert!("fast".parse::<LoopCpu>().is_err());
        for c in [LoopCpu::Auto, LoopCpu::Off, LoopCpu::Cpu(7)] {
            assert_eq!(c.to_string().parse::<LoopCpu>(), Ok(c));
        }
    }

    #[test]
    fn auto_takes_the_last_cpu_only_when_there_are_two() {
        assert_eq!(LoopCpu::Auto.resolve_among(&[0, 1]), Ok(Some(1)));
        assert_eq!(LoopCpu::Auto.resolve_among(&[2, 5, 6]), Ok(Some(6)));
        assert_eq!(LoopCpu::Auto.resolve_among(&[4]), Ok(None));
        assert_eq!(LoopCpu::Auto.resolve_among(&[]), Ok(None));
        assert_eq!(LoopCpu::Off.resolve_among(&[0, 1]), Ok(None));
        assert_eq!(LoopCpu::Cpu(0).resolve_among(&[0, 1]), Ok(Some(0)));
        let e = LoopCpu::Cpu(9).resolve_among(&[0, 1]).unwrap_err();
        assert_eq!(e.allowed, vec![0, 1]);
        assert!(e.to_string().contains("--loop-cpu 9"), "{e}");
    }

    #[test]
    fn slots_spread_over_the_cpus_in_turn() {
        assert_eq!(slot_cpu_among(0, &[0, 1]), None);
        assert_eq!(slot_cpu_among(1, &[0, 1]), Some(0));
        assert_eq!(slot_cpu_among(2, &[0, 1]), Some(1));
        assert_eq!(slot_cpu_among(3, &[0, 1]), Some(0));
        assert_eq!(slot_cpu_among(2, &[4, 6, 7]), Some(6));
        assert_eq!(slot_cpu_among(5, &[3]), None);
    }

    #[test]
    fn this_process_may_run_somewhere() {
        assert!(!allowed_cpus().is_empty());
    }

    #[test]
    fn a_pinned_child_runs_on_its_cpu_only() {
        let cpu = *allowed_cpus().last().expect("a CPU");
        let mut c = std::process::Command::new("sh");
        c.args(["-c", "grep Cpus_allowed_list /proc/self/status"]);
        pin_command(&mut c, cpu);
        let out = c.output().expect("sh runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(text.trim(), format!("Cpus_allowed_list:\t{cpu}"), "{text}");
    }
}
