//! One plant per service prefix: an exclusive `flock` on `ehas_plant_<prefix>.lock` in
//! iceoryx2's root folder, which the kernel releases when the process dies, however it dies,
//! so a killed plant never blocks its successor.
//!
//! The holder removes the file when it lets go (a plant that is killed leaves it, and the next
//! one takes it over). Removing a lock file is safe only with a check on the other side: a
//! plant that opened the file just before its holder removed it would otherwise lock a file
//! that no longer has a name, beside a successor that creates a new one. So a plant that gets
//! the lock checks that the path still names the file it locked, and starts again if not.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use super::services::setup_err;
use super::IpcError;

/// How many times [`PlantLock::acquire`] starts again after locking a file that its holder
/// removed meanwhile (each time means another plant came and went in between).
const ATTEMPTS: usize = 8;

/// An exclusive lock that only one plant per service prefix can hold; the file goes with it.
#[derive(Debug)]
pub struct PlantLock {
    file: File,
    /// The lock file.
    pub path: PathBuf,
}

impl PlantLock {
    /// The lock file of `prefix` under `dir` (iceoryx2's root folder): what a killed plant
    /// leaves behind, for a caller that knows none runs.
    pub fn path_of(dir: &Path, prefix: &str) -> PathBuf {
        let safe: String = prefix
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        dir.join(format!("ehas_plant_{safe}.lock"))
    }

    /// Takes the lock for `prefix` under `dir`.
    pub fn acquire(dir: &Path, prefix: &str) -> Result<PlantLock, IpcError> {
        std::fs::create_dir_all(dir)
            .map_err(|e| setup_err(format!("creating {}", dir.display()), e))?;
        let path = Self::path_of(dir, prefix);
        for _ in 0..ATTEMPTS {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(|e| setup_err(format!("opening {}", path.display()), e))?;
            if let Some(lock) = Self::lock_opened(file, &path, prefix)? {
                return Ok(lock);
            }
        }
        Err(IpcError::PlantAlreadyRunning {
            prefix: prefix.to_string(),
            detail: format!(
                "{} was removed under this plant {ATTEMPTS} times: plants keep starting and \
                 stopping on this prefix",
                path.display()
            ),
        })
    }
}

impl PlantLock {
    /// Locks `file`, opened at `path`: the lock, or `None` when the path no longer names the
    /// file (its holder removed it after this plant opened it: open the path again).
    fn lock_opened(file: File, path: &Path, prefix: &str) -> Result<Option<PlantLock>, IpcError> {
        // SAFETY: flock on a valid open descriptor.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            return Err(IpcError::PlantAlreadyRunning {
                prefix: prefix.to_string(),
                detail: format!("{} is locked by another process", path.display()),
            });
        }
        Ok(names_the_file(path, &file).then(|| PlantLock {
            file,
            path: path.to_path_buf(),
        }))
    }
}

impl Drop for PlantLock {
    fn drop(&mut self) {
        // still holding the lock: whoever opens the path next either locks this file after
        // it is closed, finds that the path no longer names it and starts again, or creates
        // a new one
        if names_the_file(&self.path, &self.file) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Whether `path` names the open `file` (the same device and inode).
fn names_the_file(path: &Path, file: &File) -> bool {
    match (std::fs::metadata(path), file.metadata()) {
        (Ok(p), Ok(f)) => p.dev() == f.dev() && p.ino() == f.ino(),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ehas-lock-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn one_holder_per_prefix_and_the_file_goes_with_the_lock() {
        let dir = scratch("one");
        let a = PlantLock::acquire(&dir, "test/one").expect("first");
        assert!(a.path.exists());
        let e = PlantLock::acquire(&dir, "test/one").expect_err("second");
        assert!(matches!(e, IpcError::PlantAlreadyRunning { .. }), "{e}");
        // another prefix is another lock
        let other = PlantLock::acquire(&dir, "test/two").expect("other prefix");
        let path = a.path.clone();
        drop(a);
        assert!(!path.exists(), "the lock file outlived its lock");
        let again = PlantLock::acquire(&dir, "test/one").expect("after the first let go");
        assert_eq!(again.path, path);
        drop((again, other));
        assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_file_that_lost_its_name_is_not_the_lock() {
        // a plant that opened the file just before its holder removed it
        let dir = scratch("unlinked");
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("x.lock");
        let opened = File::create(&path).expect("file");
        assert!(names_the_file(&path, &opened));
        std::fs::remove_file(&path).expect("remove");
        assert!(!names_the_file(&path, &opened), "no file at the path");
        let successor = File::create(&path).expect("new file");
        assert!(!names_the_file(&path, &opened), "another file at the path");
        assert!(names_the_file(&path, &successor));
        // locking it is no lock (the caller opens the path again), and removes nothing
        let late = PlantLock::lock_opened(opened, &path, "test/unlinked").expect("not held");
        assert!(late.is_none(), "a lock on a file that lost its name");
        assert!(path.exists(), "the successor's file was removed");
        // while the successor's file, locked, is the lock; a second taker is refused
        let held = PlantLock::lock_opened(successor, &path, "test/unlinked").expect("free");
        let held = held.expect("the file the path names");
        let again = File::open(&path).expect("open");
        let e = PlantLock::lock_opened(again, &path, "test/unlinked").expect_err("held");
        assert!(matches!(e, IpcError::PlantAlreadyRunning { .. }), "{e}");
        drop(held);
        assert!(!path.exists(), "the holder's file outlived its lock");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
