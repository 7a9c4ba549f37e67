//! File writes that never leave a half-written file behind.

use std::io::Write;
use std::path::Path;

use crate::error::LabError;

/// Writes `bytes` to a temporary file beside `path`, fsyncs it, and renames it into place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), LabError> {
    write_atomic_with(path, bytes, false)
}

/// Like [`write_atomic`], for a secret: the file is readable by its owner only (mode 0600)
/// from the moment it exists.
pub fn write_atomic_private(path: &Path, bytes: &[u8]) -> Result<(), LabError> {
    write_atomic_with(path, bytes, true)
}

fn write_atomic_with(path: &Path, bytes: &[u8], private: bool) -> Result<(), LabError> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(LabError::io("creating", dir))?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut opts = std::fs::OpenOptions::new();
        opts.write(true).create(true).truncate(true);
        #[cfg(unix)]
        if private {
            std::os::unix::fs::OpenOptionsExt::mode(&mut opts, 0o600);
        }
        #[cfg(not(unix))]
        let _ = private;
        let mut f = opts.open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(LabError::io("writing", path))?;
    sync_dir(dir)
}

/// Fsyncs a directory, so renames and new files in it survive a power cut.
pub fn sync_dir(dir: &Path) -> Result<(), LabError> {
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(LabError::io("syncing", dir))
}
