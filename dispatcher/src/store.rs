//! The queue on disk: every task in an embedded database (`redb`: pure Rust, ACID,
//! crash-safe), one record per task by its sequence number, each change committed before it
//! is acknowledged or acted on. A dispatcher killed with SIGKILL loses no accepted task: the
//! one started after it reads the file and goes on ([`Store::tasks`]).
//!
//! A record is the task as JSON ([`crate::queue::Task`]), so that the file can be read by
//! other tools too.

use std::path::{Path, PathBuf};

use redb::{Database, ReadableDatabase, ReadableTable, TableDefinition};

use crate::DispatchError;
use crate::queue::Task;

/// The tasks, by sequence number.
const TASKS: TableDefinition<u64, &str> = TableDefinition::new("tasks");

/// The database of one run's tasks.
pub struct Store {
    db: Database,
    file: PathBuf,
}

impl std::fmt::Debug for Store {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Store").field("file", &self.file).finish()
    }
}

impl Store {
    /// Opens (or creates) the database at `file`.
    ///
    /// # Errors
    /// [`DispatchError::Store`] when it cannot be opened or is not a task database.
    pub fn open(file: &Path) -> Result<Store, DispatchError> {
        let err = |e: String| DispatchError::Store {
            file: file.to_owned(),
            message: e,
        };
        if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
        }
        let db = Database::create(file).map_err(|e| err(e.to_string()))?;
        // The table exists from the start, so that reading an empty store works.
        let txn = db.begin_write().map_err(|e| err(e.to_string()))?;
        txn.open_table(TASKS).map_err(|e| err(e.to_string()))?;
        txn.commit().map_err(|e| err(e.to_string()))?;
        Ok(Store {
            db,
            file: file.to_owned(),
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> DispatchError {
        DispatchError::Store {
            file: self.file.clone(),
            message: e.to_string(),
        }
    }

    /// Writes `task`, durably (committed when this returns).
    ///
    /// # Errors
    /// [`DispatchError::Store`] when it could not be written.
    pub fn put(&self, task: &Task) -> Result<(), DispatchError> {
        let json = serde_json::to_string(task).map_err(|e| self.err(e))?;
        let txn = self.db.begin_write().map_err(|e| self.err(e))?;
        {
            let mut table = txn.open_table(TASKS).map_err(|e| self.err(e))?;
            table
                .insert(task.status.seq, json.as_str())
                .map_err(|e| self.err(e))?;
        }
        txn.commit().map_err(|e| self.err(e))
    }

    /// Every task stored, in the order they were accepted; records that cannot be read are
    /// skipped and returned as errors beside them.
    ///
    /// # Errors
    /// [`DispatchError::Store`] when the database cannot be read.
    pub fn tasks(&self) -> Result<(Vec<Task>, Vec<String>), DispatchError> {
        let txn = self.db.begin_read().map_err(|e| self.err(e))?;
        let table = txn.open_table(TASKS).map_err(|e| self.err(e))?;
        let mut tasks = Vec::new();
        let mut bad = Vec::new();
        for entry in table.iter().map_err(|e| self.err(e))? {
            let (seq, json) = entry.map_err(|e| self.err(e))?;
            match serde_json::from_str::<Task>(json.value()) {
                Ok(t) => tasks.push(t),
                Err(e) => bad.push(format!("task {}: {e}", seq.value())),
            }
        }
        Ok((tasks, bad))
    }

    /// Where it is.
    pub fn file(&self) -> &Path {
        &self.file
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::queue::Queue;
    use proto::mission::{TaskRequest, TaskState};

    #[test]
    fn tasks_written_are_read_back_by_the_next_dispatcher() {
        let dir = std::env::temp_dir().join(format!("dispatcher-store-{}", std::process::id()));
        let file = dir.join("tasks.redb");
        let _ = std::fs::remove_dir_all(&dir);
        {
            let store = Store::open(&file).expect("opens");
            let mut q = Queue::default();
            for i in 0..3 {
                let task = q
                    .submit(&TaskRequest::to(vec![[i as f64, 0.0]]), 0.0)
                    .clone();
                store.put(&task).expect("written");
            }
            let task = q.assign("t2", "r1", 3.0, 1.0).cloned().expect("there");
            store.put(&task).expect("written");
        }
        let store = Store::open(&file).expect("opens again");
        let (tasks, bad) = store.tasks().expect("read");
        assert!(bad.is_empty());
        assert_eq!(tasks.len(), 3);
        assert_eq!(tasks[1].status.state, TaskState::Assigned);
        let mut q = Queue::with(tasks);
        let next = q.submit(&TaskRequest::to(vec![[9.0, 0.0]]), 2.0);
        assert_eq!(next.status.id, "t4", "ids go on after the stored ones");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
