//! `orchestrator certs`: test certificates, a user/password dictionary, per-role message keys and
//! one ready-to-use Zenoh configuration per role, for distributed runs with mutual TLS, Zenoh user/password
//! authentication and access-control rules (docs/SECURITY.md).
//!
//! The ACL subjects are the certificates' common names: in peer-to-peer Zenoh only the
//! listening end of a link learns the dialer's user name, while with mTLS both ends see the
//! other's certificate, so only the common name identifies a peer on every link.

// OrchestratorError is large in the whole crate (its other modules return it the same way).
#![allow(clippy::result_large_err)]

use std::fs;
use std::io::{Read, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use serde_json::{json, Value};

use crate::OrchestratorError;

/// The roles of the protocol, each a certificate common name, a user name and an ACL subject.
pub const ROLES: [&str; 4] = ["plant", "observer", "controller", "orchestrator"];

/// The CA certificate's file name in the output directory.
pub const CA_FILE: &str = "ca.pem";
/// The user/password dictionary's file name (`user:password` per line).
pub const USERS_FILE: &str = "users.txt";

/// What to generate.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output directory (created when missing).
    pub dir: PathBuf,
    /// Roles to issue a key, certificate and configuration for (a subset of [`ROLES`]).
    pub roles: Vec<String>,
    /// Host names or addresses added to every certificate's SAN (besides localhost, 127.0.0.1).
    pub hosts: Vec<String>,
    /// Absolute directory the files will be at on the machines (default: `dir`, absolute).
    pub installed_at: Option<PathBuf>,
    /// Validity of the certificates from now, days.
    pub days: u32,
    /// Overwrite existing files.
    pub force: bool,
}

/// Generates every file, all or nothing: contents are made in memory, written under temporary
/// names, and renamed into place only when all writes succeeded. Returns the written paths.
pub fn generate(options: &Options) -> Result<Vec<PathBuf>, OrchestratorError> {
    let roles = checked_roles(&options.roles)?;
    if options.days == 0 {
        return Err(bad("--days", "0: allowed is 1 or more days".into()));
    }
    let dir = &options.dir;
    fs::create_dir_all(dir).map_err(|source| OrchestratorError::Output {
        path: dir.clone(),
        source,
    })?;
    let installed = match &options.installed_at {
        Some(p) if p.is_absolute() => p.clone(),
        Some(p) => {
            return Err(bad(
                "--installed-at",
                format!("{}: must be an absolute path", p.display()),
            ))
        }
        None => dir
            .canonicalize()
            .map_err(|source| OrchestratorError::Input {
                path: dir.clone(),
                source,
            })?,
    };
    let files = contents(&roles, &options.hosts, &installed, options.days)?;
    if !options.force {
        if let Some(f) = files.iter().find(|f| dir.join(&f.name).exists()) {
            return Err(OrchestratorError::Exists {
                path: dir.join(&f.name),
            });
        }
    }
    write_all(dir, &files)
}

/// One output file.
struct File {
    name: String,
    text: String,
    /// Private keys and secrets are readable by their owner only.
    secret: bool,
}

fn bad(what: &str, message: String) -> OrchestratorError {
    OrchestratorError::Certificate {
        subject: what.to_string(),
        message,
    }
}

fn checked_roles(roles: &[String]) -> Result<Vec<&'static str>, OrchestratorError> {
    let mut out: Vec<&'static str> = Vec::new();
    for r in roles {
        let known = ROLES.iter().find(|k| **k == r.as_str()).ok_or_else(|| {
            bad(
                "--roles",
                format!("`{r}`: allowed are {}", ROLES.join(", ")),
            )
        })?;
        if !out.contains(known) {
            out.push(known);
        }
    }
    if out.is_empty() {
        return Err(bad("--roles", "empty: name at least one role".into()));
    }
    Ok(out)
}

/// All file contents, in memory.
fn contents(
    roles: &[&'static str],
    hosts: &[String],
    installed: &Path,
    days: u32,
) -> Result<Vec<File>, OrchestratorError> {
    let since_epoch = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    let epoch = rcgen::date_time_ymd(1970, 1, 1);
    // A day of slack before now, for clocks of the machines that are a little behind.
    let not_before = epoch + since_epoch.saturating_sub(Duration::from_secs(86_400));
    let not_after = epoch + since_epoch + Duration::from_secs(86_400 * u64::from(days));
    let cert_error = |subject: &str| {
        let subject = subject.to_string();
        move |e: rcgen::Error| bad(&subject, e.to_string())
    };

    let ca_key = KeyPair::generate().map_err(cert_error("CA"))?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error("CA"))?;
    ca.distinguished_name = DistinguishedName::new();
    ca.distinguished_name
        .push(DnType::CommonName, "pac-cosim test CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    ca.not_before = not_before;
    ca.not_after = not_after;
    let ca_cert = ca.self_signed(&ca_key).map_err(cert_error("CA"))?;

    let mut names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    for h in hosts {
        let h = h.trim();
        if !valid_host(h) {
            return Err(bad(
                "--hosts",
                format!("`{h}`: not an IP address or a DNS name (letters, digits, `-`, `.`)"),
            ));
        }
        if !names.iter().any(|n| n == h) {
            names.push(h.to_string());
        }
    }

    let mut files = vec![File {
        name: CA_FILE.into(),
        text: ca_cert.pem(),
        secret: false,
    }];
    let mut users = String::new();
    for role in ROLES {
        users.push_str(&format!("{role}:{}\n", password()?));
    }
    let pair_keys = PairKeys::generate()?;
    for role in roles {
        let key = KeyPair::generate().map_err(cert_error(role))?;
        // A host that is not a DNS name (e.g. `bad host`) is refused here, naming it.
        let mut params = CertificateParams::new(names.clone())
            .map_err(|e| bad("--hosts", format!("{}: {e}", names.join(", "))))?;
        params.distinguished_name = DistinguishedName::new();
        params.distinguished_name.push(DnType::CommonName, *role);
        params.is_ca = IsCa::ExplicitNoCa;
        params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // Every peer both listens and dials: its certificate serves both ends of a link.
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        params.not_before = not_before;
        params.not_after = not_after;
        let cert = params
            .signed_by(&key, &ca_cert, &ca_key)
            .map_err(cert_error(role))?;
        files.push(File {
            name: format!("{role}.pem"),
            text: cert.pem(),
            secret: false,
        });
        files.push(File {
            name: format!("{role}-key.pem"),
            text: key.serialize_pem(),
            secret: true,
        });
        let password = users
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{role}:")))
            .unwrap_or_default();
        files.push(File {
            name: keys_file(role),
            text: pair_keys.file_of(role),
            secret: true,
        });
        let config = zenoh_config(role, password, installed)?;
        files.push(File {
            name: format!("{role}.json5"),
            text: format!(
                "// Zenoh configuration of the {role} (generated by `orchestrator certs`, see\n\
                 // docs/SECURITY.md): peer mode, TLS only, mutual TLS, user/password, ACL.\n\
                 // Start with: {bin} --zenoh-config {dir}/{role}.json5 --connect tls/HOST:PORT\n{}\n",
                serde_json::to_string_pretty(&config).unwrap_or_default(),
                bin = if *role == "orchestrator" {
                    "orchestrator run SCENARIO --remote"
                } else {
                    role
                },
                dir = installed.display(),
            ),
            secret: true,
        });
    }
    files.push(File {
        name: USERS_FILE.into(),
        text: users,
        secret: true,
    });
    Ok(files)
}

fn valid_host(h: &str) -> bool {
    h.parse::<std::net::IpAddr>().is_ok()
        || (h.len() <= 253
            && h.split('.').all(|label| {
                !label.is_empty()
                    && label.len() <= 63
                    && !label.starts_with('-')
                    && !label.ends_with('-')
                    && label.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
            }))
}

/// 128 random bits, hex.
fn password() -> Result<String, OrchestratorError> {
    random_hex::<16>()
}

/// `N` random bytes from the system, hex.
fn random_hex<const N: usize>() -> Result<String, OrchestratorError> {
    let path = Path::new("/dev/urandom");
    let mut bytes = [0u8; N];
    fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|source| OrchestratorError::Input {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn utf8(path: &Path) -> Result<String, OrchestratorError> {
    path.to_str()
        .map(str::to_string)
        .ok_or_else(|| bad("--installed-at", format!("{}: not UTF-8", path.display())))
}

/// The Zenoh configuration of one role.
fn zenoh_config(role: &str, password: &str, dir: &Path) -> Result<Value, OrchestratorError> {
    let file = |name: String| utf8(&dir.join(name));
    let (cert, key) = (
        file(format!("{role}.pem"))?,
        file(format!("{role}-key.pem"))?,
    );
    Ok(json!({
        "mode": "peer",
        // Replaced by --listen. Every peer listens: of two gossiping peers only the one with the
        // greater id dials the other.
        "listen": { "endpoints": ["tls/0.0.0.0:0"] },
        "scouting": {
            // Peers meet through --connect and gossip, never by multicast.
            "multicast": { "enabled": false },
            "gossip": { "enabled": true, "autoconnect_strategy": "greater-zid" },
        },
        "transport": {
            // The queued transport, unlike the flag-only default: over TLS, Zenoh 1.10's
            // low-latency transport stalled a participant's outputs mid-run in 3 of 3
            // clean-machine test runs (docs/SECURITY.md).
            "unicast": { "lowlatency": false },
            "link": {
                // No plain TCP listener or dial at all.
                "protocols": ["tls"],
                "tls": {
                    "root_ca_certificate": file(CA_FILE.into())?,
                    "listen_private_key": key,
                    "listen_certificate": cert,
                    "connect_private_key": key,
                    "connect_certificate": cert,
                    "enable_mtls": true,
                    "verify_name_on_connect": true,
                },
            },
            "auth": {
                "usrpwd": {
                    "user": role,
                    "password": password,
                    // The listening end of each link checks the dialer against it.
                    "dictionary_file": file(USERS_FILE.into())?,
                },
            },
        },
        "access_control": access_control(),
        // The role's message keys: every message is tagged for each receiver and checked by it
        // (runtime::tags), which the ACL alone does not make airtight under load.
        "metadata": { "pac": { "message_keys": file(keys_file(role))? } },
    }))
}

/// The file of a role's message keys.
pub fn keys_file(role: &str) -> String {
    format!("{role}-keys.toml")
}

/// One random HMAC-SHA-256 key per ordered pair of roles (sender, receiver), a role with itself
/// included (a session receives its own messages); each role's file holds only the keys of the
/// pairs it is in, so one role's files cannot tag a message from a second role to a third.
struct PairKeys {
    /// `keys[sender][receiver]`, indices into [`ROLES`], hex.
    keys: Vec<Vec<String>>,
}

impl PairKeys {
    fn generate() -> Result<PairKeys, OrchestratorError> {
        let mut keys = Vec::new();
        for _ in ROLES {
            let row: Result<Vec<String>, OrchestratorError> =
                ROLES.iter().map(|_| random_hex::<32>()).collect();
            keys.push(row?);
        }
        Ok(PairKeys { keys })
    }

    fn file_of(&self, role: &str) -> String {
        let me = ROLES.iter().position(|r| *r == role).unwrap_or_default();
        let mut text = format!(
            "# Message keys of the {role} (generated by `orchestrator certs`, docs/SECURITY.md):\n\
             # HMAC-SHA-256, one key per sender -> receiver pair. [send] tags what the {role}\n\
             # sends to each role; [receive] checks what each role sends to the {role}.\n\
             role = \"{role}\"\n\n[send]\n"
        );
        for (to, name) in ROLES.iter().enumerate() {
            text.push_str(&format!("{name} = \"{}\"\n", self.keys[me][to]));
        }
        text.push_str("\n[receive]\n");
        for (from, name) in ROLES.iter().enumerate() {
            text.push_str(&format!("{name} = \"{}\"\n", self.keys[from][me]));
        }
        text
    }
}

/// What each role may publish and which liveliness tokens it may declare (`pac/*/...`).
fn role_keys(role: &str) -> (Vec<String>, Vec<String>) {
    if role == "orchestrator" {
        (
            vec!["pac/*/control".into(), "pac/*/*/instantiate".into()],
            vec![
                "pac/*/subscribed/orchestrator".into(),
                "pac/*/alive/orchestrator/*".into(),
            ],
        )
    } else {
        (
            ["out", "step", "copies", "ready", "failure"]
                .iter()
                .map(|k| format!("pac/*/{role}/{k}"))
                .collect(),
            vec![
                format!("pac/*/alive/{role}/*"),
                format!("pac/*/subscribed/{role}"),
                format!("pac/*/started/{role}"),
                format!("pac/services/{role}/*"),
            ],
        )
    }
}

/// The ACL, the same in every role's file: each receiver enforces it on what it receives.
/// Default deny; a message is allowed only by a rule whose key expression includes its key, so a
/// put on a wildcard key (`pac/R/**`) is denied too.
pub fn access_control() -> Value {
    const ALL: [&str; 9] = [
        "put",
        "delete",
        "declare_subscriber",
        "query",
        "reply",
        "declare_queryable",
        "liveliness_token",
        "liveliness_query",
        "declare_liveliness_subscriber",
    ];
    let mut rules = vec![
        // With default deny Zenoh filters egress too: send anything to an authenticated role.
        json!({ "id": "egress-to-roles", "permission": "allow", "flows": ["egress"],
                "messages": ALL, "key_exprs": ["**"] }),
        // Any role may subscribe to and follow the liveliness of any run key.
        json!({ "id": "subscribe", "permission": "allow", "flows": ["ingress"],
                "messages": ["declare_subscriber", "declare_liveliness_subscriber",
                             "liveliness_query"],
                "key_exprs": ["pac/**"] }),
    ];
    let mut policies = vec![json!({
        "id": "every-role",
        "rules": ["egress-to-roles", "subscribe"],
        "subjects": ROLES,
    })];
    let mut subjects = Vec::new();
    for role in ROLES {
        let (puts, tokens) = role_keys(role);
        rules.push(
            json!({ "id": format!("{role}-publishes"), "permission": "allow",
                           "flows": ["ingress"], "messages": ["put"], "key_exprs": puts }),
        );
        rules.push(
            json!({ "id": format!("{role}-tokens"), "permission": "allow",
                           "flows": ["ingress"], "messages": ["liveliness_token"],
                           "key_exprs": tokens }),
        );
        subjects.push(json!({ "id": role, "cert_common_names": [role] }));
        policies.push(json!({
            "id": format!("{role}-own-keys"),
            "rules": [format!("{role}-publishes"), format!("{role}-tokens")],
            "subjects": [role],
        }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Writes every file under a temporary name, then renames them all; on a failure removes what it
/// wrote, so no half-written set is left.
fn write_all(dir: &Path, files: &[File]) -> Result<Vec<PathBuf>, OrchestratorError> {
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |temps: &[(PathBuf, PathBuf)]| {
        for (t, _) in temps {
            let _ = fs::remove_file(t);
        }
    };
    for f in files {
        let path = dir.join(&f.name);
        let temp = dir.join(format!(".{}.tmp-{}", f.name, std::process::id()));
        let mode = if f.secret { 0o600 } else { 0o644 };
        let written = fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(mode)
            .open(&temp)
            .and_then(|mut out| {
                out.write_all(f.text.as_bytes())
                    .and_then(|_| out.sync_all())
            });
        if let Err(source) = written {
            let _ = fs::remove_file(&temp);
            cleanup(&temps);
            return Err(OrchestratorError::Output { path, source });
        }
        temps.push((temp, path));
    }
    for (i, (temp, path)) in temps.iter().enumerate() {
        if let Err(source) = fs::rename(temp, path) {
            cleanup(&temps[i..]);
            return Err(OrchestratorError::Output {
                path: path.clone(),
                source,
            });
        }
    }
    Ok(temps.into_iter().map(|(_, p)| p).collect())
}
