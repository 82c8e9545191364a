//! The MPI transport of a data-parallel run (feature `mpi`): a [`Comm`] over
//! `MPI_COMM_WORLD` of the system's MPI, through the `mpi` crate (rsmpi).

use crate::dist::{check_counts, Comm, CommError};
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives};
use mpi::Threading;
use std::sync::Mutex;
use std::time::Instant;

/// The communicator and the counts and displacements of the last exchange
/// (kept, so that an exchange allocates nothing).
struct World {
    comm: SimpleCommunicator,
    counts: Vec<i32>,
    displs: Vec<i32>,
}

/// `MPI_COMM_WORLD`, initialised with `MPI_THREAD_SERIALIZED`: the trainer
/// calls MPI from whichever thread runs it, one call at a time (the mutex
/// makes that so). Dropping it finalises MPI.
pub struct MpiComm {
    world: Mutex<World>,
    rank: usize,
    size: usize,
    seconds: Mutex<f64>,
    // Declared last: MPI is finalised after the communicator is gone.
    _universe: Universe,
}

// SAFETY: MPI was initialised with MPI_THREAD_SERIALIZED (checked in
// `init`), which allows calls from any thread as long as no two are
// concurrent; every call goes through the `world` mutex.
unsafe impl Send for MpiComm {}
// SAFETY: as for Send: shared access only reaches MPI through the mutex.
unsafe impl Sync for MpiComm {}

impl MpiComm {
    /// Initialises MPI (once per process).
    pub fn init() -> Result<MpiComm, CommError> {
        let (universe, threading) = mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| CommError("MPI was already initialised".into()))?;
        if threading < Threading::Serialized {
            return Err(CommError(format!(
                "this MPI offers thread level {threading:?}; horde needs Serialized"
            )));
        }
        let world = universe.world();
        let (rank, size) = (world.rank() as usize, world.size() as usize);
        Ok(MpiComm {
            world: Mutex::new(World {
                comm: world,
                counts: Vec::with_capacity(size),
                displs: Vec::with_capacity(size),
            }),
            rank,
            size,
            seconds: Mutex::new(0.0),
            _universe: universe,
        })
    }

    /// The MPI library's version line.
    pub fn library_version() -> String {
        mpi::environment::library_version().unwrap_or_else(|_| "unknown MPI".into())
    }
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn allgather(&self, local: &[u8], counts: &[usize], out: &mut [u8]) -> Result<(), CommError> {
        let t = Instant::now();
        check_counts(self, local, counts, out)?;
        let too_big = || CommError("allgather: more than 2 GiB in one exchange".into());
        {
            let mut world = self
                .world
                .lock()
                .map_err(|_| CommError("a thread panicked inside MPI".into()))?;
            let World {
                comm,
                counts: c,
                displs,
            } = &mut *world;
            c.clear();
            displs.clear();
            let mut at = 0i32;
            for &n in counts {
                let n = i32::try_from(n).map_err(|_| too_big())?;
                c.push(n);
                displs.push(at);
                at = at.checked_add(n).ok_or_else(too_big)?;
            }
            let mut part = PartitionMut::new(out, &c[..], &displs[..]);
            comm.all_gather_varcount_into(local, &mut part);
        }
        if let Ok(mut s) = self.seconds.lock() {
            *s += t.elapsed().as_secs_f64();
        }
        Ok(())
    }
    fn seconds(&self) -> f64 {
        self.seconds.lock().map(|s| *s).unwrap_or(0.0)
    }
}

/// Ends every rank of the job (`MPI_Abort` on `MPI_COMM_WORLD`) with exit
/// code `code`, taking no lock (so a panic hook may call it).
pub fn abort_world(code: i32) -> ! {
    // SAFETY: MPI_Abort may be called from any thread once MPI is
    // initialised; the world communicator is a constant handle.
    unsafe {
        mpi::ffi::MPI_Abort(mpi::ffi::RSMPI_COMM_WORLD, code);
    }
    std::process::exit(code)
}
