//! `fleet certs`: a certificate authority and one certificate per host or process, for zenoh's
//! TLS links with mutual authentication (`--tls DIR/NAME` on every binary).
//!
//! `DIR/ca.pem` and `DIR/ca.key` are the authority; each name gets `DIR/NAME.pem` (signed by
//! the authority, for both server and client authentication) and `DIR/NAME.key`. Subject
//! alternative names: the name, `localhost`, `127.0.0.1` and the addresses given. An authority
//! already in `DIR` is reused, so a host added later gets a certificate the others trust.
//! Private keys are written with mode 0600, and never over an existing file of another mode.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

use crate::FleetError;

/// What `fleet certs` wrote.
#[derive(Debug, Default)]
pub struct Written {
    /// Whether the authority was made now (not found in the folder).
    pub new_ca: bool,
    /// The files written, certificates and keys.
    pub files: Vec<PathBuf>,
}

fn cert_err(path: &Path) -> impl Fn(rcgen::Error) -> FleetError + '_ {
    move |e| FleetError::Certificate {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Makes (or reuses) the authority in `dir` and a certificate for each of `names`, valid for
/// the name, `localhost`, `127.0.0.1` and `addresses`.
///
/// # Errors
/// A name that is not a plain file name, or a file that cannot be read or written.
pub fn make(
    dir: &Path,
    names: &[String],
    addresses: &[std::net::IpAddr],
) -> Result<Written, FleetError> {
    for name in names {
        if name.is_empty() || name == "ca" || name.contains(['/', '\\']) || name.starts_with('.') {
            return Err(FleetError::Certificate {
                path: dir.join(name),
                message: format!("`{name}` is not a usable certificate name"),
            });
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| FleetError::io(dir, e))?;
    let (ca_pem, ca_key) = (dir.join("ca.pem"), dir.join("ca.key"));
    let mut written = Written::default();
    let issuer = if ca_pem.exists() && ca_key.exists() {
        let key_text = read(&ca_key)?;
        let key = KeyPair::from_pem(&key_text).map_err(cert_err(&ca_key))?;
        Issuer::from_ca_cert_pem(&read(&ca_pem)?, key).map_err(cert_err(&ca_pem))?
    } else {
        let mut params = CertificateParams::new(Vec::<String>::new()).map_err(cert_err(&ca_pem))?;
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(DnType::CommonName, "fleet certificate authority");
        params.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        let key = KeyPair::generate().map_err(cert_err(&ca_key))?;
        let cert = params.self_signed(&key).map_err(cert_err(&ca_pem))?;
        write_private(&ca_key, &key.serialize_pem())?;
        write_public(&ca_pem, &cert.pem())?;
        written.new_ca = true;
        written.files.extend([ca_pem.clone(), ca_key.clone()]);
        Issuer::new(params, key)
    };
    for name in names {
        let mut sans = vec![name.clone(), "localhost".to_owned(), "127.0.0.1".to_owned()];
        sans.extend(addresses.iter().map(ToString::to_string));
        sans.dedup();
        let (pem, key_path) = (
            dir.join(format!("{name}.pem")),
            dir.join(format!("{name}.key")),
        );
        let mut params = CertificateParams::new(sans).map_err(cert_err(&pem))?;
        params
            .distinguished_name
            .push(DnType::CommonName, name.as_str());
        params.key_usages = vec![
            KeyUsagePurpose::DigitalSignature,
            KeyUsagePurpose::KeyEncipherment,
        ];
        params.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let key = KeyPair::generate().map_err(cert_err(&key_path))?;
        let cert = params.signed_by(&key, &issuer).map_err(cert_err(&pem))?;
        write_private(&key_path, &key.serialize_pem())?;
        write_public(&pem, &cert.pem())?;
        written.files.extend([pem, key_path]);
    }
    Ok(written)
}

fn read(path: &Path) -> Result<String, FleetError> {
    std::fs::read_to_string(path).map_err(|e| FleetError::io(path, e))
}

fn write_public(path: &Path, text: &str) -> Result<(), FleetError> {
    std::fs::write(path, text).map_err(|e| FleetError::io(path, e))
}

/// Writes a private key readable by its owner only. An existing file is replaced, not
/// rewritten in place, so that it never holds the new key under an old, wider mode.
fn write_private(path: &Path, text: &str) -> Result<(), FleetError> {
    let tmp = path.with_extension("key.tmp");
    let _ = std::fs::remove_file(&tmp);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&tmp)
        .map_err(|e| FleetError::io(&tmp, e))?;
    file.write_all(text.as_bytes())
        .and_then(|()| file.sync_all())
        .map_err(|e| FleetError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| FleetError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn an_authority_and_certificates_with_private_keys_only_the_owner_reads() {
        let dir = std::env::temp_dir().join(format!("fleet-certs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let names = ["host-a".to_owned(), "host-b".to_owned()];
        let w = make(&dir, &names, &["10.0.0.2".parse().expect("ip")]).expect("certs");
        assert!(w.new_ca);
        assert_eq!(w.files.len(), 6);
        for f in ["ca.key", "host-a.key", "host-b.key"] {
            let mode = std::fs::metadata(dir.join(f))
                .expect(f)
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "{f}");
        }
        let ca = std::fs::read_to_string(dir.join("ca.pem")).expect("ca");
        // A host added later is signed by the same authority.
        let again = make(&dir, &["host-c".to_owned()], &[]).expect("certs");
        assert!(!again.new_ca);
        assert_eq!(std::fs::read_to_string(dir.join("ca.pem")).expect("ca"), ca);
        assert!(dir.join("host-c.pem").exists());
        assert!(make(&dir, &["../x".to_owned()], &[]).is_err());
        assert!(make(&dir, &["ca".to_owned()], &[]).is_err());
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
