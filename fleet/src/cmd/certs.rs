//! `fleet certs`: a certificate authority and certificates for `tls/` endpoints.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

#[derive(clap::Args)]
pub(crate) struct CertsArgs {
    /// The folder of the authority and the certificates.
    dir: PathBuf,
    /// A host or process to certify (repeatable); its certificate is valid for NAME,
    /// localhost, 127.0.0.1 and every --ip.
    #[arg(long = "name", required = true)]
    names: Vec<String>,
    /// An address the certified hosts are reached at (repeatable).
    #[arg(long = "ip")]
    ips: Vec<std::net::IpAddr>,
}

pub(crate) fn certs(args: CertsArgs) -> Result<ExitCode> {
    let written = fleet::certs::make(&args.dir, &args.names, &args.ips)?;
    if !written.new_ca {
        println!("reused the authority in {}", args.dir.display());
    }
    for f in &written.files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
