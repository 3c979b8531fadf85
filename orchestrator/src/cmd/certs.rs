//! `orchestrator certs`: generate test certificates (a CA, one key and certificate per role), a
//! user/password dictionary and one Zenoh configuration per role (DIR/<role>.json5: TLS only,
//! mutual TLS, user/password, access control) for distributed runs; see docs/SECURITY.md.

use super::prelude::*;

#[derive(clap::Args)]
pub struct Args {
    pub dir: PathBuf,
    /// Roles to issue a certificate and configuration for.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "plant,observer,controller,orchestrator"
    )]
    pub roles: Vec<String>,
    /// Host names or addresses of the machines, added to every certificate (besides
    /// localhost and 127.0.0.1): each peer dials the others by the addresses they announce.
    #[arg(long, value_delimiter = ',', value_name = "HOST")]
    pub hosts: Vec<String>,
    /// The absolute directory the files will be in on the machines (default: DIR).
    #[arg(long, value_name = "DIR")]
    pub installed_at: Option<PathBuf>,
    /// Validity of the certificates, days from now.
    #[arg(long, default_value_t = 365)]
    pub days: u32,
    /// Overwrite existing files.
    #[arg(long)]
    pub force: bool,
}

pub fn execute(args: Args) -> Result<(), OrchestratorError> {
    let options = orchestrator::certs::Options {
        dir: args.dir,
        roles: args.roles,
        hosts: args.hosts,
        installed_at: args.installed_at,
        days: args.days,
        force: args.force,
    };
    for path in orchestrator::certs::generate(&options)? {
        println!("{}", path.display());
    }
    Ok(())
}
