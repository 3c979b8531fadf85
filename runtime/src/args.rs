//! Connection options of every binary and the Zenoh configuration they give.

use std::path::PathBuf;
use std::time::Duration;

use protocol::wire::PROTOCOL_VERSION;
use zenoh::Config;

use crate::RuntimeError;

/// Connection options every participant binary (and the orchestrator) accepts.
#[derive(Debug, Clone, clap::Args)]
pub struct ZenohArgs {
    /// Run id: all keys are scoped under `pac/<run>/`.
    #[arg(long, default_value = "default")]
    pub run: String,
    /// Endpoint to connect to (repeatable), e.g. tcp/orchestrator-host:7447; in client mode,
    /// the Zenoh router(s).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// `peer`: sessions meet each other directly (gossip, or --connect/--listen). `client`:
    /// this session talks only to the Zenoh router it --connects to (`orchestrator router`),
    /// for sites whose processes cannot reach each other directly.
    #[arg(long, value_enum, default_value_t = SessionMode::Peer)]
    pub mode: SessionMode,
    /// Endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A Zenoh configuration file (JSON5); --connect and --listen are added to it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// How long to wait for a peer or a message before giving up, s.
    #[arg(long, default_value_t = 30.0)]
    pub timeout: f64,
    /// Once stepping, how long to wait for any one step's message before the run fails, s: a
    /// participant slower than this, or a link cut for longer, ends the run with the step named.
    #[arg(long, default_value_t = 10.0, value_parser = positive_seconds)]
    pub step_timeout: f64,
    /// Zenoh's low-latency unicast transport instead of the queued one: faster per step, but
    /// it can wedge a process (docs/DISTRIBUTED.md, "Transport"), so `serve` and `sweep` never
    /// use it. A link is low-latency only when both ends ask for it.
    #[arg(long = "low-latency-transport")]
    pub low_latency: bool,
    /// The queued transport: the default; accepted so that scripts that asked for it still run.
    #[arg(long = "queued-transport", hide = true, conflicts_with = "low_latency")]
    pub queued_transport: bool,
    /// Fault injection for tests: SIGKILL this process when it reaches this step.
    #[arg(long, hide = true, value_name = "STEP")]
    pub kill_self_at_step: Option<u64>,
    /// Fault injection for tests: stall SECONDS before stepping from STEP (a slow participant).
    #[arg(long, hide = true, value_name = "STEP:SECONDS", value_parser = step_and_seconds)]
    pub stall_at_step: Option<(u64, f64)>,
    /// Protocol version to speak (only to test how other versions are refused).
    #[arg(long, hide = true, default_value_t = PROTOCOL_VERSION)]
    pub protocol_version: u32,
    /// Return from opening the session without waiting for the peers gossip names (the
    /// orchestrator's session of one run of a sweep: its handshake waits for what it needs).
    #[arg(skip)]
    pub open_before_scouted: bool,
    /// Which of the runs at once this is (a sweep's job): services run its participants on a
    /// CPU of that slot (the Instantiate's `loop_slot`, `runtime::affinity`).
    #[arg(skip)]
    pub loop_slot: Option<u32>,
    /// Where this run's own session listens, for services to start its participants connected
    /// there only (the Instantiate's `rendezvous`, `runtime::service`); empty: none.
    #[arg(skip)]
    pub rendezvous: Vec<String>,
}

impl Default for ZenohArgs {
    fn default() -> Self {
        ZenohArgs {
            run: "default".into(),
            connect: Vec::new(),
            mode: SessionMode::Peer,
            listen: Vec::new(),
            zenoh_config: None,
            timeout: 30.0,
            step_timeout: 10.0,
            low_latency: false,
            queued_transport: false,
            kill_self_at_step: None,
            stall_at_step: None,
            protocol_version: PROTOCOL_VERSION,
            open_before_scouted: false,
            loop_slot: None,
            rendezvous: Vec::new(),
        }
    }
}

/// How a session joins the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SessionMode {
    Peer,
    Client,
}

impl ZenohArgs {
    /// The Zenoh configuration: peer mode, the queued transport unless `--low-latency-transport`,
    /// explicit endpoints; multicast scouting only when no endpoint is given.
    pub fn config(&self) -> Result<Config, RuntimeError> {
        if self.mode == SessionMode::Client {
            return self.client_config();
        }
        let mut config = match &self.zenoh_config {
            Some(path) => from_file(path)?,
            None => {
                let mut c = transport_defaults(self.low_latency)?;
                set(&mut c, "mode", "\"peer\"")?;
                // Of two gossiping peers only the one with the greater id dials: two peers
                // dialling each other at once can both be refused and stay unconnected.
                set(
                    &mut c,
                    "scouting/gossip/autoconnect_strategy",
                    "\"greater-zid\"",
                )?;
                if self.open_before_scouted {
                    // Opening returns once the configured endpoints are connected, not after
                    // the peers gossip names are dialled too (up to scouting/delay, 500 ms):
                    // next to long-lived services gossip still names the sessions of runs
                    // that just ended, and a run's session then waited the whole delay.
                    set(&mut c, "open/return_conditions/connect_scouted", "false")?;
                }
                c
            }
        };
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", &json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", &json_list(&self.listen))?;
        } else if self.zenoh_config.is_none() && !self.connect.is_empty() {
            // A session that only dials can still be dialled by gossip: of two peers only the
            // one with the greater id dials, so a peer without a reachable listener stays cut
            // off from every peer whose id is greater (half of them, at random).
            set(
                &mut config,
                "listen/endpoints",
                &json_list(&default_listen(&self.connect)),
            )?;
        }
        if self.zenoh_config.is_none() && !(self.connect.is_empty() && self.listen.is_empty()) {
            set(&mut config, "scouting/multicast/enabled", "false")?;
        }
        Ok(config)
    }

    /// Client mode: the session dials the router(s) of `--connect` and nothing else; it does
    /// not listen (a client is reached only through its router) and does not scout.
    fn client_config(&self) -> Result<Config, RuntimeError> {
        if self.connect.is_empty() {
            return Err(RuntimeError::Options {
                message: "--mode client needs --connect ENDPOINT (the Zenoh router, e.g. one \
                          started by `orchestrator router`)"
                    .into(),
            });
        }
        if !self.listen.is_empty() {
            return Err(RuntimeError::Options {
                message: "--mode client does not listen: a client is reached through its \
                          router; drop --listen"
                    .into(),
            });
        }
        let mut config = match &self.zenoh_config {
            Some(path) => from_file(path)?,
            None => transport_defaults(self.low_latency)?,
        };
        set(&mut config, "mode", "\"client\"")?;
        set(&mut config, "connect/endpoints", &json_list(&self.connect))?;
        // A client started before its router keeps dialling for --timeout instead of failing
        // at once (Zenoh's client default), so start order does not matter.
        let wait_ms = (self.timeout().as_millis() as u64).max(1);
        set(&mut config, "connect/timeout_ms", &wait_ms.to_string())?;
        set(&mut config, "scouting/multicast/enabled", "false")?;
        Ok(config)
    }

    /// The command-line arguments that give these options back (for a child participant).
    pub fn to_args(&self) -> Vec<String> {
        let mut a: Vec<String> = vec!["--run".into(), self.run.clone()];
        for e in &self.connect {
            a.extend(["--connect".into(), e.clone()]);
        }
        for e in &self.listen {
            a.extend(["--listen".into(), e.clone()]);
        }
        if self.mode == SessionMode::Client {
            a.extend(["--mode".into(), "client".into()]);
        }
        if let Some(path) = &self.zenoh_config {
            a.extend(["--zenoh-config".into(), path.display().to_string()]);
        }
        a.extend(["--timeout".into(), self.timeout.to_string()]);
        a.extend(["--step-timeout".into(), self.step_timeout.to_string()]);
        if self.low_latency {
            a.push("--low-latency-transport".into());
        }
        if let Some(step) = self.kill_self_at_step {
            a.extend(["--kill-self-at-step".into(), step.to_string()]);
        }
        if let Some((step, seconds)) = self.stall_at_step {
            a.extend(["--stall-at-step".into(), format!("{step}:{seconds}")]);
        }
        if self.protocol_version != PROTOCOL_VERSION {
            a.extend([
                "--protocol-version".into(),
                self.protocol_version.to_string(),
            ]);
        }
        a
    }

    pub fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout.clamp(0.001, 1e6))
    }

    pub fn step_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.step_timeout.clamp(0.001, 1e6))
    }
}

fn positive_seconds(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.001..=1e6).contains(&v) => Ok(v),
        _ => Err(format!(
            "`{text}`: allowed is a number of seconds in 0.001..=1e6"
        )),
    }
}

fn step_and_seconds(text: &str) -> Result<(u64, f64), String> {
    let (step, seconds) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}`: expected STEP:SECONDS"))?;
    let step = step.parse().map_err(|e| format!("step `{step}`: {e}"))?;
    let seconds = positive_seconds(seconds)?;
    Ok((step, seconds))
}

/// The configuration of a Zenoh router that the clients of a run meet at: listening on
/// `listen`, the queued transport unless `low_latency` (a link is low-latency only when both
/// ends ask for it), no multicast scouting (its clients are told where it is).
pub fn router_config(
    listen: &[String],
    zenoh_config: Option<&std::path::Path>,
    low_latency: bool,
) -> Result<Config, RuntimeError> {
    let mut config = match zenoh_config {
        Some(path) => from_file(path)?,
        None => {
            let mut c = transport_defaults(low_latency)?;
            set(&mut c, "scouting/multicast/enabled", "false")?;
            c
        }
    };
    set(&mut config, "mode", "\"router\"")?;
    if !listen.is_empty() {
        set(&mut config, "listen/endpoints", &json_list(listen))?;
    }
    Ok(config)
}

fn from_file(path: &std::path::Path) -> Result<Config, RuntimeError> {
    Config::from_file(path).map_err(|e| RuntimeError::Config {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// Zenoh's defaults (the queued unicast transport), or the low-latency one with `low_latency`
/// (~25 % more steps/s on a 2-core machine; see [`ZenohArgs::low_latency`] for its cost).
fn transport_defaults(low_latency: bool) -> Result<Config, RuntimeError> {
    let mut c = Config::default();
    if low_latency {
        set(&mut c, "transport/unicast/lowlatency", "true")?;
        set(&mut c, "transport/unicast/qos/enabled", "false")?;
    }
    Ok(c)
}

fn set(c: &mut Config, key: &str, value: &str) -> Result<(), RuntimeError> {
    c.insert_json5(key, value)
        .map_err(|source| RuntimeError::ConfigValue {
            key: key.to_string(),
            value: value.to_string(),
            source,
        })
}

/// Where a session that was only told where to connect listens: on loopback when every
/// endpoint it dials is on this host, on every interface otherwise; always on a port the
/// system picks (announced to the peers by gossip).
pub fn default_listen(connect: &[String]) -> Vec<String> {
    let local = connect.iter().all(|e| {
        let address = e.split_once('/').map_or(e.as_str(), |(_, a)| a);
        let host = address.rsplit_once(':').map_or(address, |(h, _)| h);
        matches!(host, "127.0.0.1" | "localhost" | "[::1]") || host.starts_with("127.")
    });
    let host = if local { "127.0.0.1" } else { "0.0.0.0" };
    vec![format!("tcp/{host}:0")]
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}
