//! Unit tests of `src/affinity.rs`.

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
fn auto_takes_the_least_pinned_cpu_and_the_last_on_a_tie() {
    let auto = |allowed: &[usize], pinned: &[usize]| LoopCpu::Auto.resolve_among(allowed, pinned);
    assert_eq!(auto(&[0, 1], &[0, 0]), Ok(Some(1)));
    assert_eq!(auto(&[0, 1], &[]), Ok(Some(1)));
    assert_eq!(auto(&[2, 5, 6], &[1, 1, 1]), Ok(Some(6)));
    // Another run's three participants on CPU 1: this one goes to CPU 0.
    assert_eq!(auto(&[0, 1], &[0, 3]), Ok(Some(0)));
    assert_eq!(auto(&[2, 5, 6], &[3, 0, 3]), Ok(Some(5)));
    assert_eq!(auto(&[4], &[0]), Ok(None));
    assert_eq!(auto(&[], &[]), Ok(None));
    assert_eq!(LoopCpu::Off.resolve_among(&[0, 1], &[]), Ok(None));
    assert_eq!(LoopCpu::Cpu(0).resolve_among(&[0, 1], &[5, 0]), Ok(Some(0)));
    let e = LoopCpu::Cpu(9).resolve_among(&[0, 1], &[]).unwrap_err();
    assert_eq!(e.allowed, vec![0, 1]);
    assert!(e.to_string().contains("--loop-cpu 9"), "{e}");
}

#[test]
fn only_a_list_of_one_cpu_is_a_pin() {
    assert_eq!(single_cpu("3"), Some(3));
    assert_eq!(single_cpu(" 1\n"), Some(1));
    assert_eq!(single_cpu("0-1"), None);
    assert_eq!(single_cpu("0,2"), None);
}

#[test]
fn a_pinned_child_is_counted_on_its_cpu() {
    let allowed = allowed_cpus();
    let cpu = *allowed.last().expect("a CPU");
    let i = allowed.len() - 1;
    let mut c = std::process::Command::new("sleep");
    c.arg("30");
    pin_command(&mut c, cpu, true);
    let mut child = c.spawn().expect("sleep runs");
    // Pinned before exec: the child is at least one of the processes on that CPU alone.
    let during = pinned_processes(&allowed)[i];
    let _ = child.kill();
    let _ = child.wait();
    assert!(during >= 1, "{during}");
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
    pin_command(&mut c, cpu, true);
    let out = c.output().expect("sh runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.trim(), format!("Cpus_allowed_list:\t{cpu}"), "{text}");
}

#[test]
fn a_pinned_child_runs_as_batch_and_an_unpinned_one_as_its_parent() {
    let cpu = *allowed_cpus().last().expect("a CPU");
    // Field 41 of /proc/<pid>/stat is the policy (3: SCHED_BATCH); the command name in
    // field 2 ("(cut)") has no space, so a split on spaces counts the fields right.
    let policy = |pin: bool| {
        let mut c = std::process::Command::new("sh");
        c.args(["-c", "cut -d' ' -f41 /proc/self/stat"]);
        if pin {
            pin_command(&mut c, cpu, true);
        }
        let out = c.output().expect("sh runs");
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    };
    assert_eq!(policy(true), libc::SCHED_BATCH.to_string());
    // SAFETY: sched_getscheduler only reads this process's policy.
    let own = unsafe { libc::sched_getscheduler(0) };
    assert_eq!(policy(false), own.to_string());
}
