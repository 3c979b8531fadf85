//! Which CPU the processes of one lock-step loop share.
//!
//! A distributed step is a chain of thread hand-overs, three per hop and nine per step: the
//! sender's step thread writes to a socket, the receiver's Zenoh I/O thread wakes its receive
//! worker, which wakes the receiver's step thread. Only one of them has work at a time. On one
//! CPU each hand-over is a context switch (a few µs). Spread over CPUs, most become the wake-up
//! of an idle CPU, which on a virtual machine is a halted vCPU woken by an interrupt: `perf
//! sched timehist` of a paper run on this project's 2-vCPU machine showed 25–90 µs between a
//! wake-up and the wakee running, where the same hand-over on the busy CPU took 5–10 µs. So the
//! orchestrator starts the participants of a local run on one CPU (`orchestrator run
//! --loop-cpu`), as `taskset` would, and a participant service runs each hosted run's
//! participant on the CPU of the run's sweep job (the Instantiate's `loop_slot`). A pinned
//! loop also runs under `SCHED_BATCH`, so that a woken thread waits for the running one to
//! block instead of preempting it ([`pin_command`]). Participants started by hand can be
//! pinned with `taskset -c N chrt -b 0`.

use std::str::FromStr;

/// The CPU choice for a loop's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LoopCpu {
    /// Of the CPUs this process may use, the one the fewest processes are pinned to alone
    /// (other runs' loops, so that runs started side by side spread), the last of those on a
    /// tie; none if it may use only one (everything is on it already).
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

/// Lets every thread of this process run on any CPU again, once its loop has ended: a
/// participant's teardown (its unit's, its Zenoh session's close) then need not share the loop
/// CPU with the next run a sweep job starts there (hosted runs overlap it with the next run's
/// start). The kernel keeps the set within what the process's cgroup allows. Best effort: a
/// thread it cannot move stays where it is.
pub fn release_loop_cpu() {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return;
    };
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes within it, and
    // sched_setaffinity only reads size_of::<cpu_set_t>() bytes of it.
    unsafe {
        let mut every: libc::cpu_set_t = std::mem::zeroed();
        for c in 0..libc::CPU_SETSIZE as usize {
            libc::CPU_SET(c, &mut every);
        }
        for tid in tasks
            .flatten()
            .filter_map(|t| t.file_name().to_str()?.parse::<libc::pid_t>().ok())
        {
            let _ = libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), &every);
        }
    }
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
    /// The CPU to pin the loop to, among `allowed` (this process's CPUs), `pinned[i]` being
    /// how many processes run on `allowed[i]` alone.
    pub fn resolve_among(
        self,
        allowed: &[usize],
        pinned: &[usize],
    ) -> Result<Option<usize>, CpuNotAllowed> {
        match self {
            LoopCpu::Off => Ok(None),
            LoopCpu::Auto if allowed.len() < 2 => Ok(None),
            LoopCpu::Auto => Ok(allowed
                .iter()
                .enumerate()
                .rev()
                .min_by_key(|(i, _)| pinned.get(*i).copied().unwrap_or(0))
                .map(|(_, cpu)| *cpu)),
            LoopCpu::Cpu(cpu) if allowed.contains(&cpu) => Ok(Some(cpu)),
            LoopCpu::Cpu(cpu) => Err(CpuNotAllowed {
                cpu,
                allowed: allowed.to_vec(),
            }),
        }
    }

    /// The CPU to pin the loop to, among this process's CPUs.
    pub fn resolve(self) -> Result<Option<usize>, CpuNotAllowed> {
        let allowed = allowed_cpus();
        let pinned = match self {
            LoopCpu::Auto => pinned_processes(&allowed),
            _ => Vec::new(),
        };
        self.resolve_among(&allowed, &pinned)
    }
}

/// The CPU [`LoopCpu::Auto`] picks here.
pub fn auto() -> Option<usize> {
    LoopCpu::Auto.resolve().ok().flatten()
}

/// The CPU a `Cpus_allowed_list` value names when it names one alone ("3"; not "0-1" or "0,2").
fn single_cpu(list: &str) -> Option<usize> {
    list.trim().parse().ok()
}

/// For each CPU of `allowed`, how many user processes of this system are pinned to it alone
/// (read from /proc; kernel threads, which have no memory map and are per CPU anyway, are not
/// counted, nor processes that vanish while it is read).
pub fn pinned_processes(allowed: &[usize]) -> Vec<usize> {
    let mut counts = vec![0; allowed.len()];
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return counts;
    };
    for entry in entries.flatten() {
        if !entry
            .file_name()
            .to_string_lossy()
            .bytes()
            .all(|b| b.is_ascii_digit())
        {
            continue;
        }
        let Ok(status) = std::fs::read_to_string(entry.path().join("status")) else {
            continue;
        };
        if !status.lines().any(|l| l.starts_with("VmSize:")) {
            continue;
        }
        let cpu = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .and_then(single_cpu);
        if let Some(i) = cpu.and_then(|c| allowed.iter().position(|a| *a == c)) {
            counts[i] += 1;
        }
    }
    counts
}

/// The CPU of a run that an Instantiate's `loop_slot` names, among `allowed` (0: none; with
/// fewer than two CPUs, none either).
pub fn slot_cpu_among(loop_slot: u32, allowed: &[usize]) -> Option<usize> {
    let slot = usize::try_from(loop_slot.checked_sub(1)?).ok()?;
    (allowed.len() >= 2).then(|| allowed[slot % allowed.len()])
}

/// Makes `command`'s process run on `cpu` only, from its first instruction (every thread it
/// starts inherits that), as `taskset -c cpu` does, and with `batch` under `SCHED_BATCH`, as
/// `chrt -b 0` does.
///
/// Why batch: on one CPU a woken thread of the normal policy may preempt the thread that woke
/// it. `perf sched` of a paper run showed it once per hop: the step thread's put wakes its
/// Zenoh worker to transmit (`StageIn::push_network_message` → tokio `unpark`), the worker
/// preempts the step thread in the middle of the put, and the step thread runs again for its
/// last 10 µs once the worker parks: two context switches per hop for nothing, since only one
/// thread of the loop has work at a time. A batch thread woken never preempts (the kernel's
/// wakeup check skips every policy but `SCHED_NORMAL`); it runs when the running one blocks.
/// Batch is the normal policy otherwise (same nice, same time slices), and a process may
/// always take it, so a refusal (a sandbox that filters the call) only leaves the policy
/// as it was.
pub fn pin_command(command: &mut std::process::Command, cpu: usize, batch: bool) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec; it only fills stack values
    // and makes two system calls, both async-signal-safe, and allocates nothing.
    unsafe {
        command.pre_exec(move || {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            let normal = libc::sched_param { sched_priority: 0 };
            if batch {
                let _ = libc::sched_setscheduler(0, libc::SCHED_BATCH, &normal);
            }
            Ok(())
        });
    }
}

#[cfg(test)]
#[path = "tests/affinity.rs"]
mod tests;
