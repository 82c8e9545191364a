//! The ranks of a data-parallel run. Under `mpirun`/`srun`, a horde built
//! with `--features mpi` joins `MPI_COMM_WORLD` (see `horde_ppo::dist` for
//! how a run is split and why its bits equal one process's); otherwise the
//! process is a run of its own. Rank 0 prints and writes the files; an error
//! or a panic on any rank ends every rank, naming the rank.

use horde_ppo::dist::Comm;
use std::sync::{Arc, Mutex};

/// The transport, once joined (taken back by [`finish`]).
static WORLD: Mutex<Option<Arc<dyn Comm>>> = Mutex::new(None);

/// Whether an MPI launcher started this process (Open MPI, MPICH/PMI, PMIx).
fn launched_by_mpi() -> Option<String> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .find_map(|v| std::env::var(v).ok().map(|_| v.to_string()))
}

/// The number of ranks an MPI launcher started, where it says.
fn launched_size() -> Option<usize> {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse().ok())
}

/// Refuses to run `command` (one that does not split its work over ranks)
/// as one of several ranks: every rank would do all of it.
pub fn refuse_unsplit(command: &str) -> anyhow::Result<()> {
    match launched_size() {
        Some(k) if k > 1 => anyhow::bail!(
            "`horde {command}` does not split its work over ranks ({k} were started, each \
             would run all of it and write the same outputs); only `horde train`, `seeds`, \
             `sweep` and `tradeoff` do: run it without mpirun"
        ),
        _ => Ok(()),
    }
}

/// Joins the job's ranks when an MPI launcher started this process.
pub fn init() -> anyhow::Result<()> {
    let Some(var) = launched_by_mpi() else {
        return Ok(());
    };
    #[cfg(feature = "mpi")]
    {
        let _ = &var;
        let comm = horde_ppo::mpi::MpiComm::init().map_err(|e| anyhow::anyhow!("MPI: {e}"))?;
        let rank = comm.rank();
        if comm.size() > 1 {
            // A panic on one rank would leave the others waiting forever in
            // their next exchange: end the whole job instead.
            let hook = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                hook(info);
                super::err_line(format_args!("rank {rank}: panicked; ending every rank"));
                horde_ppo::mpi::abort_world(101);
            }));
        }
        *WORLD.lock().unwrap_or_else(|p| p.into_inner()) = Some(Arc::new(comm));
        Ok(())
    }
    #[cfg(not(feature = "mpi"))]
    {
        let size = std::env::var(&var).unwrap_or_default();
        if var == "PMIX_RANK" || size != "1" {
            anyhow::bail!(
                "started by an MPI launcher ({var} is set), but this horde was built without \
                 MPI: build it with `cargo build --release --features mpi` (needs the system's \
                 MPI, e.g. Debian's libopenmpi-dev and libclang-dev) to train across ranks"
            );
        }
        Ok(())
    }
}

/// The ranks of this run (one process unless [`init`] joined MPI).
pub fn world() -> Arc<dyn Comm> {
    WORLD
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone()
        .unwrap_or_else(horde_ppo::dist::single)
}

/// After an error on this rank of a multi-rank run: prints it naming the
/// rank and ends every rank (the others may be waiting for this one). Does
/// nothing for one process.
pub fn fail(message: &str) {
    let comm = world();
    if comm.size() > 1 {
        super::err_line(format_args!(
            "rank {} of {}: {message}; ending every rank",
            comm.rank(),
            comm.size()
        ));
        #[cfg(feature = "mpi")]
        horde_ppo::mpi::abort_world(1);
    }
}

/// Leaves MPI at the end of a run: waits until every rank got here (so
/// that rank 0 has written its files before any rank exits), then
/// finalises it.
pub fn finish() {
    let taken = WORLD.lock().unwrap_or_else(|p| p.into_inner()).take();
    if let Some(comm) = &taken {
        let _ = horde_ppo::dist::any(&**comm, false);
    }
    drop(taken);
}

/// What every rank must agree on before a run starts: the build (version
/// and a SHA-256 of the executable) and the run's config (as JSON; the
/// error names the keys that differ).
pub fn check_same_run(comm: &dyn Comm, config_json: &str) -> anyhow::Result<()> {
    if comm.size() == 1 {
        return Ok(());
    }
    horde_ppo::dist::check_same(comm, "build", &build_id())?;
    let all = horde_ppo::dist::gather_all(comm, config_json.as_bytes())?;
    let parse = |b: &[u8]| serde_json::from_slice::<serde_json::Value>(b).unwrap_or_default();
    let first = parse(&all[0]);
    let mut differ = Vec::new();
    for (r, b) in all.iter().enumerate().skip(1) {
        let v = parse(b);
        let keys: Vec<String> = match (first.as_object(), v.as_object()) {
            (Some(a), Some(o)) => a
                .keys()
                .chain(o.keys().filter(|k| !a.contains_key(*k)))
                .filter(|k| a.get(*k) != o.get(*k))
                .map(|k| {
                    let show = |x: Option<&serde_json::Value>| {
                        x.map_or_else(|| "(none)".to_string(), |x| x.to_string())
                    };
                    format!("{k} = {} (rank 0: {})", show(o.get(k)), show(a.get(k)))
                })
                .collect(),
            _ if b != &all[0] => vec!["a config that differs".into()],
            _ => Vec::new(),
        };
        if !keys.is_empty() {
            differ.push(format!("rank {r} has {}", keys.join(", ")));
        }
    }
    if differ.is_empty() {
        Ok(())
    } else {
        anyhow::bail!(
            "the ranks were not given the same run: {} (every rank needs the same flags and config file)",
            differ.join("; ")
        )
    }
}

/// `horde VERSION, executable sha256 HEX` (or the reason it cannot be read).
fn build_id() -> String {
    use sha2::{Digest, Sha256};
    let exe = std::env::current_exe().and_then(std::fs::read);
    match exe {
        Ok(bytes) => {
            let h: String = Sha256::digest(&bytes)
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
            format!("horde {}, executable sha256 {h}", env!("CARGO_PKG_VERSION"))
        }
        Err(e) => format!(
            "horde {}, executable unreadable ({e})",
            env!("CARGO_PKG_VERSION")
        ),
    }
}
