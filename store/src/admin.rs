//! The node's admin file, `LABDIR/node.admin`: where the running node's signing surface
//! listens and the token that opens it.
//!
//! Signing as the lab (`POST /api/submit`, `/api/records`) is not on the public web: the
//! node serves it on a loopback listener of its own and only to a request that carries this
//! token. The node makes a fresh token at every start and writes the file readable by its
//! owner only (like `lab.key`), so what may sign is what may read the lab directory; a web
//! page a lab member opens can neither read it nor guess it. `rb2 submit`, `rb2 publish` and
//! `rb2 export` find the node through this file, whether or not it has a public `[http]`.

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

use crate::error::LabError;
use crate::lab::LabDir;

/// What `node.admin` holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdminFile {
    /// The admin listener, e.g. `127.0.0.1:41234`.
    pub addr: SocketAddr,
    /// 32 random bytes, hex: the `Authorization: Bearer` value the admin surface requires.
    pub token: String,
}

impl AdminFile {
    /// A fresh token for a node whose admin surface listens on `addr`, written to `dir`.
    pub fn create(dir: &LabDir, addr: SocketAddr) -> Result<AdminFile, LabError> {
        let mut bytes = [0u8; 32];
        rand::RngCore::fill_bytes(&mut rand::rngs::OsRng, &mut bytes);
        let file = AdminFile {
            addr,
            token: hex::encode(bytes),
        };
        // Two plain fields: serialising cannot fail.
        let text = serde_json::to_string_pretty(&file).unwrap_or_default() + "\n";
        crate::fsutil::write_atomic_private(&dir.admin(), text.as_bytes())?;
        Ok(file)
    }

    /// The file of the node that runs (or ran) in `dir`; `None` if there is none.
    pub fn read(dir: &LabDir) -> Result<Option<AdminFile>, LabError> {
        let path = dir.admin();
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(LabError::io("reading", &path)(e)),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| LabError::AdminFile {
                path,
                why: e.to_string(),
            })
    }

    /// Removes the file if it is still this one (a node stopping; a newer node's is kept).
    pub fn remove(&self, dir: &LabDir) {
        if AdminFile::read(dir).ok().flatten().as_ref() == Some(self) {
            let _ = std::fs::remove_file(dir.admin());
        }
    }

    /// Whether `presented` is this token, compared in constant time.
    pub fn accepts(&self, presented: &str) -> bool {
        let (a, b) = (self.token.as_bytes(), presented.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_admin_file_is_private_and_its_token_fresh() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = LabDir(tmp.path().to_path_buf());
        assert_eq!(AdminFile::read(&dir).unwrap(), None);
        let addr: SocketAddr = "127.0.0.1:4000".parse().unwrap();
        let a = AdminFile::create(&dir, addr).unwrap();
        assert_eq!(AdminFile::read(&dir).unwrap().as_ref(), Some(&a));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.admin()).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "readable by others: {mode:o}");
        }
        assert!(a.accepts(&a.token));
        assert!(!a.accepts(&a.token[1..]));
        assert!(!a.accepts(&"0".repeat(64)));
        let b = AdminFile::create(&dir, addr).unwrap();
        assert_ne!(a.token, b.token);
        a.remove(&dir);
        assert!(dir.admin().exists(), "a newer node's file was removed");
        b.remove(&dir);
        assert!(!dir.admin().exists());
    }
}
