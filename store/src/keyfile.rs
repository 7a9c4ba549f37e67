//! Secret key files: one JSON object per key, written once with owner-only permissions.
//!
//! `{"kind": "rb2-secret-key", "public_key": "<hex>", "secret_key": "<hex>"}`. The public
//! half is stored too so a reader can check the file is intact.

use std::path::Path;

use ed25519_dalek::SigningKey;
use rb2_protocol::keys::PublicKey;
use serde::{Deserialize, Serialize};

use crate::error::LabError;

#[derive(Debug, Serialize, Deserialize)]
struct KeyFile {
    kind: String,
    public_key: String,
    secret_key: String,
}

const KIND: &str = "rb2-secret-key";

/// A fresh signing key from the operating system's entropy. Key generation lives here, not
/// in `rb2-protocol`, which must never create entropy.
pub fn generate() -> SigningKey {
    SigningKey::generate(&mut rand::rngs::OsRng)
}

/// Writes `key` to a new file at `path` (refusing to overwrite), mode 0600.
pub fn write_new(path: &Path, key: &SigningKey) -> Result<(), LabError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(LabError::io("creating", dir))?;
    }
    let body = KeyFile {
        kind: KIND.into(),
        public_key: hex::encode(key.verifying_key().as_bytes()),
        secret_key: hex::encode(key.to_bytes()),
    };
    // A struct of three strings: serialising it cannot fail.
    let text = serde_json::to_string_pretty(&body).unwrap_or_default() + "\n";
    let mut opts = std::fs::OpenOptions::new();
    opts.write(true).create_new(true);
    #[cfg(unix)]
    std::os::unix::fs::OpenOptionsExt::mode(&mut opts, 0o600);
    let mut f = opts.open(path).map_err(LabError::io(
        "creating key file (it must not exist yet)",
        path,
    ))?;
    std::io::Write::write_all(&mut f, text.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(LabError::io("writing key file", path))
}

/// Reads and checks a key file.
pub fn read(path: &Path) -> Result<SigningKey, LabError> {
    let bad = |why: String| LabError::KeyFile {
        path: path.to_path_buf(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(LabError::io("reading key file", path))?;
    let kf: KeyFile =
        serde_json::from_str(&text).map_err(|e| bad(format!("not an rb2 key file ({e})")))?;
    if kf.kind != KIND {
        return Err(bad(format!("kind is {:?}, expected {KIND:?}", kf.kind)));
    }
    let mut secret = [0u8; 32];
    hex::decode_to_slice(kf.secret_key.trim(), &mut secret)
        .map_err(|_| bad("secret_key is not 64 hex digits".into()))?;
    let key = SigningKey::from_bytes(&secret);
    if hex::encode(key.verifying_key().as_bytes()) != kf.public_key.trim() {
        return Err(bad(
            "public_key does not match secret_key (damaged file?)".into()
        ));
    }
    Ok(key)
}

/// A public key given as 64 hex digits or as the path of a key file.
pub fn public_key_arg(arg: &str) -> Result<PublicKey, LabError> {
    let mut bytes = [0u8; 32];
    if hex::decode_to_slice(arg.trim(), &mut bytes).is_ok() {
        return PublicKey::from_bytes(&bytes).map_err(|e| LabError::PublicKey {
            arg: arg.to_owned(),
            why: e.to_string(),
        });
    }
    Ok(PublicKey::from(&read(Path::new(arg))?))
}
