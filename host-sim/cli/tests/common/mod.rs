//! Fixtures shared by the end-to-end tests of the `eyecatch` binaries.

use std::fs;
use std::path::PathBuf;

/// A fresh directory under the system temp dir, unique to this process, test file (its
/// crate name) and test; removed when dropped.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `eyecatch-{test file}-{pid}-{name}`, empty.
    pub fn new(name: &str) -> Self {
        let suite = env!("CARGO_CRATE_NAME");
        let dir = std::env::temp_dir().join(format!("eyecatch-{suite}-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    /// A file in it.
    pub fn path(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}
