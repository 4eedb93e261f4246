//! The password hasher: a few dedicated threads run every Argon2id hash and verification, and a
//! semaphore with as many permits caps the hashes in flight.
//!
//! Argon2id takes about 19 MiB per hash. Each thread keeps one such buffer and computes every
//! hash in it ([`super::password`]), so the process holds at most `threads` of them however
//! many logins arrive. A login that
//! finds no free permit is refused at once (`too_many_logins`, 429) instead of queueing. The
//! permit travels with the job: it is released when the hash ends, even if the request that
//! asked for it has gone.

use super::password::Memory;
use std::sync::Arc;
use std::sync::mpsc;
use tokio::sync::{OwnedSemaphorePermit, Semaphore, oneshot};

type Job = Box<dyn FnOnce(&mut Memory) + Send>;

/// The pool (see the module doc).
#[derive(Debug)]
pub struct HashPool {
    permits: Arc<Semaphore>,
    jobs: mpsc::Sender<Job>,
}

impl HashPool {
    /// `threads` hasher threads (at least one).
    pub fn new(threads: usize) -> Self {
        let threads = threads.max(1);
        let (jobs, rx) = mpsc::channel::<Job>();
        let rx = Arc::new(std::sync::Mutex::new(rx));
        for i in 0..threads {
            let rx = Arc::clone(&rx);
            let spawned = std::thread::Builder::new()
                .name(format!("featherlift-hash-{i}"))
                .spawn(move || {
                    let mut memory = Memory::new();
                    loop {
                        let job = {
                            let rx = rx.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                            rx.recv()
                        };
                        match job {
                            Ok(job) => job(&mut memory),
                            Err(_) => return,
                        }
                    }
                });
            if let Err(e) = spawned {
                tracing::error!(error = %e, "cannot start a password hasher thread");
            }
        }
        Self {
            permits: Arc::new(Semaphore::new(threads)),
            jobs,
        }
    }

    /// Runs `f` on a hasher thread, with that thread's hash memory, if a permit is free now;
    /// `None` when all are taken. The answer is `None` too if the job could not run.
    pub fn try_run<T, F>(&self, f: F) -> Option<impl Future<Output = Option<T>> + use<T, F>>
    where
        T: Send + 'static,
        F: FnOnce(&mut Memory) -> T + Send + 'static,
    {
        let permit: OwnedSemaphorePermit = Arc::clone(&self.permits).try_acquire_owned().ok()?;
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move |memory| {
            let answer = f(memory);
            drop(permit);
            let _ = tx.send(answer);
        });
        let sent = self.jobs.send(job).is_ok();
        Some(async move {
            if !sent {
                return None;
            }
            rx.await.ok()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn excess_jobs_are_refused_at_once_and_permits_come_back() {
        let pool = HashPool::new(1);
        let (release, wait) = std::sync::mpsc::channel::<()>();
        let first = pool
            .try_run(move |_| {
                let _ = wait.recv();
                1
            })
            .unwrap();
        assert!(pool.try_run(|_| 2).is_none(), "the only permit is taken");
        release.send(()).unwrap();
        assert_eq!(first.await, Some(1));
        assert_eq!(pool.try_run(|_| 3).unwrap().await, Some(3));
    }
}
