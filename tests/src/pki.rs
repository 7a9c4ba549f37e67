//! Link certificates for the TLS stories, made by the federation's own scripts
//! (`deploy/tls/link-ca.sh`, `link-cert.sh`, openssl) as an admin would make them, so the
//! tests also prove the recipe.

use std::path::Path;

use rb2_store::lab::TlsSection;

/// Whether `openssl` runs (the scripts need it).
pub fn openssl_available() -> bool {
    std::process::Command::new("openssl")
        .arg("version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn script(name: &str, args: &[&str]) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/tls")
        .join(name);
    let out = std::process::Command::new("bash")
        .arg(&path)
        .args(args)
        .output()
        .expect("bash runs");
    assert!(
        out.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A link CA under `dir/NAME-ca` and, for each `(node, SANs)`, a link certificate with those
/// subject alternative names (`IP:…`, `DNS:…`), valid 30 days.
pub fn pki_with_sans(dir: &Path, name: &str, nodes: &[(&str, Vec<String>)]) -> Vec<TlsSection> {
    let ca = dir.join(format!("{name}-ca"));
    script("link-ca.sh", &[ca.to_str().unwrap(), "30"]);
    let out = dir.join(format!("{name}-certs"));
    nodes
        .iter()
        .map(|(n, sans)| {
            let mut args = vec![ca.to_str().unwrap(), out.to_str().unwrap(), n];
            args.extend(sans.iter().map(String::as_str));
            args.extend(["--days", "30"]);
            script("link-cert.sh", &args);
            TlsSection {
                ca: ca.join("ca.pem"),
                certificate: out.join(format!("{n}.pem")),
                key: out.join(format!("{n}.key")),
            }
        })
        .collect()
}

/// `pki_with_sans` with one SAN, 127.0.0.1, for every node (the loopback stories).
pub fn pki(dir: &Path, name: &str, nodes: &[&str]) -> Vec<TlsSection> {
    let nodes: Vec<(&str, Vec<String>)> = nodes
        .iter()
        .map(|n| (*n, vec!["IP:127.0.0.1".to_owned()]))
        .collect();
    pki_with_sans(dir, name, &nodes)
}
