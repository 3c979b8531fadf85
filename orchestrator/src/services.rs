//! The three participant services (`plant serve`, `observer serve`, `controller serve`) started
//! on loopback, for a sweep whose caller names none (`pac_cosim.sweep` without `connect`). The
//! plant's listens on a free port, the hub; the others connect to it. They are stopped when
//! this is dropped.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use protocol::wire::Role;

use crate::OrchestratorError;

pub struct LocalServices {
    children: Vec<Child>,
    /// The endpoint a sweep connects to (`tcp/127.0.0.1:PORT`).
    pub hub: String,
}

impl LocalServices {
    /// Starts the services from the participant binaries in `bin_dir`.
    pub fn start(bin_dir: &Path) -> Result<LocalServices, OrchestratorError> {
        let hub = format!("tcp/127.0.0.1:{}", crate::distributed::free_port()?);
        let mut services = LocalServices {
            children: Vec::new(),
            hub,
        };
        for role in Role::PARTICIPANTS {
            let program = bin_dir.join(role.name());
            let mut command = Command::new(&program);
            command.arg("serve");
            if role == Role::Plant {
                command.args(["--listen", &services.hub]);
            } else {
                command.args(["--connect", &services.hub, "--listen", "tcp/127.0.0.1:0"]);
            }
            let child = command
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn()
                .map_err(|source| OrchestratorError::Spawn { program, source })?;
            // Pushed at once: a later failure still stops the ones started.
            services.children.push(child);
        }
        Ok(services)
    }
}

impl Drop for LocalServices {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
