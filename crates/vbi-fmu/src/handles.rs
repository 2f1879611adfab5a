//! Live-handle registry: `fmi2Component` and `fmi2FMUstate` values are opaque tokens looked up here, never dereferenced.
//!
//! A handle is not a pointer: it packs a generation (48 bits) and the index of a slot (16 bits),
//!
//! ```text
//! token = generation << 16 | index
//! ```
//!
//! Generations come from one counter of the library (every instance and every FMU state gets a
//! new one), which starts at a random value in each loaded copy of the library. A token is live
//! exactly when the slot it names holds it now. A freed handle (its slot emptied or holding a
//! newer generation), a state passed as an instance, a state of another instance, a handle of
//! another copy of the library (`Bridge.so` and `Vehicle.so` loaded side by side count from
//! different random starts) or any other value fails the check and is refused (fmi2Error),
//! without reading any memory it points to.
//!
//! Instances live in [`INSTANCES`], a table of this library with one slot per live instance,
//! read without a lock (a check is a compare of the token with the slot's and a load of the
//! slot's pointer; instantiation and freeing take a mutex). FMU states live in their
//! instance's [`StateTable`], so that `fmi2FreeInstance` frees the states the importer left, as
//! FMI 2.0 requires (section 2.1.8: all memory allocated since fmi2Instantiate is freed by
//! fmi2FreeInstance).
//!
//! Concurrency: FMI 2.0 lets different instances be called from different threads, never one
//! instance from two threads at once. The table is safe for the former; a call racing
//! fmi2FreeInstance of the same instance breaks the latter rule and is not defended against.

use std::ffi::c_void;
use std::hash::{BuildHasher, Hasher};
use std::ptr::{self, NonNull};
use std::sync::atomic::{AtomicPtr, AtomicU64, Ordering};
use std::sync::Mutex;

use crate::fmustate::Snapshot;
use crate::instance::Instance;
use vbi_core::{Error, Result};

// Tokens are 64-bit values carried in pointers.
const _: () = assert!(usize::BITS == 64, "vbi-fmu handles need 64-bit pointers");

const INDEX_BITS: u32 = 16;
const INDEX_MASK: u64 = (1 << INDEX_BITS) - 1;
/// Generations fit the bits above the index.
const GEN_LIMIT: u64 = 1 << (64 - INDEX_BITS);

/// Live instances per loaded library, and live FMU states per instance (the index field).
pub const MAX_LIVE: usize = 1 << INDEX_BITS;

/// The next generation, shared by instances and FMU states; 0 until the first handle is made,
/// then counting up from a random start below `GEN_LIMIT / 2` (so at least 2^47 handles follow).
static NEXT_GEN: AtomicU64 = AtomicU64::new(0);

/// A random start for the generations: std's random hasher keys (random per process) over the
/// address of a static of this copy of the library (different for each copy in one process).
fn random_start() -> u64 {
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_usize(&NEXT_GEN as *const AtomicU64 as usize);
    1 + h.finish() % (GEN_LIMIT / 2)
}

/// A new token for slot `index`.
fn new_token(index: usize) -> Result<u64> {
    if NEXT_GEN.load(Ordering::Relaxed) == 0 {
        let _ = NEXT_GEN.compare_exchange(0, random_start(), Ordering::Relaxed, Ordering::Relaxed);
    }
    let g = NEXT_GEN.fetch_add(1, Ordering::Relaxed);
    if g >= GEN_LIMIT {
        return Err(Error::Fmi(
            "this library has handed out 2^47 handles; no new handle can be unique".into(),
        ));
    }
    Ok(g << INDEX_BITS | index as u64)
}

/// The slot index of a token.
#[inline]
fn index_of(token: u64) -> usize {
    (token & INDEX_MASK) as usize
}

/// A slot of the instance table: the token of the instance in it and the instance (0 and NULL
/// when empty).
struct Slot {
    token: AtomicU64,
    ptr: AtomicPtr<Instance>,
}

/// The instances of this library. All zero (empty) at start, so the 1 MiB table costs only the
/// pages that live slots touch.
static INSTANCES: [Slot; MAX_LIVE] = [const {
    Slot {
        token: AtomicU64::new(0),
        ptr: AtomicPtr::new(ptr::null_mut()),
    }
}; MAX_LIVE];

/// Free slots of [`INSTANCES`] (a stack of indices below `used`), taken and returned under the
/// mutex. A static array rather than a `Vec`: the library keeps no heap memory after its last
/// instance is freed, so an importer that dlcloses it leaks nothing.
struct Alloc {
    free: [u16; MAX_LIVE],
    n_free: usize,
    used: usize,
}

impl Alloc {
    fn take(&mut self) -> Option<usize> {
        if self.n_free > 0 {
            self.n_free -= 1;
            return Some(self.free[self.n_free] as usize);
        }
        (self.used < MAX_LIVE).then(|| {
            self.used += 1;
            self.used - 1
        })
    }

    fn give_back(&mut self, index: usize) {
        // At most `used` <= MAX_LIVE indices are ever free, and each fits 16 bits.
        self.free[self.n_free] = index as u16;
        self.n_free += 1;
    }
}

static ALLOC: Mutex<Alloc> = Mutex::new(Alloc {
    free: [0; MAX_LIVE],
    n_free: 0,
    used: 0,
});

fn alloc() -> std::sync::MutexGuard<'static, Alloc> {
    // A panic never happens while the lock is held; a poisoned lock still holds a valid table.
    ALLOC.lock().unwrap_or_else(|e| e.into_inner())
}

/// Registers an instance; its handle is what fmi2Instantiate returns. When the table is full
/// the instance comes back with the error (so that it can still log it).
pub fn insert(inst: Box<Instance>) -> std::result::Result<*mut c_void, (Box<Instance>, Error)> {
    let mut a = alloc();
    let index = match a.take() {
        Some(i) => i,
        None => {
            let e = Error::Fmi(format!(
                "{MAX_LIVE} instances of this FMU are alive in this process; free some with \
                 fmi2FreeInstance before instantiating more"
            ));
            return Err((inst, e));
        }
    };
    let token = match new_token(index) {
        Ok(t) => t,
        Err(e) => {
            a.give_back(index);
            return Err((inst, e));
        }
    };
    let slot = &INSTANCES[index];
    slot.ptr.store(Box::into_raw(inst), Ordering::Relaxed);
    slot.token.store(token, Ordering::Release);
    Ok(token as usize as *mut c_void)
}

/// The live instance behind `c`, or None for any value that is not a live handle of this library.
#[inline]
pub fn lookup(c: *mut c_void) -> Option<NonNull<Instance>> {
    let token = c as usize as u64;
    let slot = &INSTANCES[index_of(token)];
    if slot.token.load(Ordering::Acquire) != token {
        return None;
    }
    // NULL only for the token 0 (NULL) matching an empty slot.
    NonNull::new(slot.ptr.load(Ordering::Relaxed))
}

/// The instance behind a live handle, for Rust callers (tests, tools linking the library).
///
/// # Safety
/// No other reference to this instance may be alive (FMI 2.0: one instance is never called from
/// two threads at once), and it must not be freed while the reference is used.
pub unsafe fn instance<'a>(c: *mut c_void) -> Option<&'a mut Instance> {
    lookup(c).map(|p| &mut *p.as_ptr())
}

/// Unregisters the instance behind `c` and hands it back (None when `c` is not live: a second
/// fmi2FreeInstance of one handle is ignored).
pub fn remove(c: *mut c_void) -> Option<Box<Instance>> {
    let mut a = alloc();
    let p = lookup(c)?;
    let index = index_of(c as usize as u64);
    let slot = &INSTANCES[index];
    slot.token.store(0, Ordering::Release);
    slot.ptr.store(ptr::null_mut(), Ordering::Relaxed);
    a.give_back(index);
    // SAFETY: the pointer came from Box::into_raw in `insert`, and the slot that held it is
    // now empty, so no later lookup can return it.
    Some(unsafe { Box::from_raw(p.as_ptr()) })
}

/// The FMU states of one instance, by token (the same packing as instance handles, with
/// generations from the same counter, so a token of another instance or an instance handle is
/// not live here). A slot holds its state's token (0 when free).
#[derive(Default)]
pub struct StateTable {
    slots: Vec<(u64, Option<Snapshot>)>,
    free: Vec<usize>,
}

impl StateTable {
    /// Stores a new state and returns its token.
    pub fn insert(&mut self, s: Snapshot) -> Result<*mut c_void> {
        let index = match self.free.pop() {
            Some(i) => i,
            None if self.slots.len() < MAX_LIVE => {
                self.slots.push((0, None));
                self.slots.len() - 1
            }
            None => {
                return Err(Error::Fmi(format!(
                    "{MAX_LIVE} FMU states of this instance are alive; free some with \
                     fmi2FreeFMUstate"
                )))
            }
        };
        let token = match new_token(index) {
            Ok(t) => t,
            Err(e) => {
                self.free.push(index);
                return Err(e);
            }
        };
        self.slots[index] = (token, Some(s));
        Ok(token as usize as *mut c_void)
    }

    fn index(&self, token: *mut c_void) -> Result<usize> {
        let t = token as usize as u64;
        let index = index_of(t);
        match self.slots.get(index) {
            Some((live, Some(_))) if *live == t => Ok(index),
            _ => Err(not_live(token)),
        }
    }

    /// The slot of `token` whether or not its state is lent out (by [`StateTable::take`]).
    fn index_any(&self, token: *mut c_void) -> Result<usize> {
        let t = token as usize as u64;
        let index = index_of(t);
        match self.slots.get(index) {
            Some((live, _)) if *live == t && t != 0 => Ok(index),
            _ => Err(not_live(token)),
        }
    }

    /// The state behind a live token of this instance.
    pub fn get(&self, token: *mut c_void) -> Result<&Snapshot> {
        let i = self.index(token)?;
        Ok(self.slots[i].1.as_ref().expect("a live slot holds a state"))
    }

    /// The state behind a live token, to overwrite in place.
    pub fn get_mut(&mut self, token: *mut c_void) -> Result<&mut Snapshot> {
        let i = self.index(token)?;
        Ok(self.slots[i].1.as_mut().expect("a live slot holds a state"))
    }

    /// Takes the state behind a live token out (its slot stays reserved); give it back with
    /// [`StateTable::put_back`].
    pub fn take(&mut self, token: *mut c_void) -> Result<Snapshot> {
        let i = self.index(token)?;
        Ok(self.slots[i].1.take().expect("a live slot holds a state"))
    }

    /// Puts a state taken by [`StateTable::take`] back.
    pub fn put_back(&mut self, token: *mut c_void, s: Snapshot) {
        if let Ok(i) = self.index_any(token) {
            self.slots[i].1 = Some(s);
        }
    }

    /// Replaces the state behind a live token.
    pub fn replace(&mut self, token: *mut c_void, s: Snapshot) -> Result<()> {
        let i = self.index(token)?;
        self.slots[i].1 = Some(s);
        Ok(())
    }

    /// Frees the state behind a live token.
    pub fn remove(&mut self, token: *mut c_void) -> Result<()> {
        let i = self.index(token)?;
        self.slots[i] = (0, None);
        self.free.push(i);
        Ok(())
    }

    /// How many states are alive.
    pub fn len(&self) -> usize {
        self.slots.len() - self.free.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cold]
fn not_live(token: *mut c_void) -> Error {
    if token.is_null() {
        Error::Fmi("FMUstate is NULL".into())
    } else {
        Error::Fmi(format!(
            "FMUstate {token:p} is not a live state of this instance (freed, from another \
             instance, or not a state at all)"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn snap(t: f64) -> Snapshot {
        Snapshot {
            guid: "{g}".into(),
            state: crate::state_machine::State::StepComplete,
            stop_time: Some(t),
            model: crate::model::ModelSnapshot {
                reals: vec![t],
                ints: vec![],
            },
        }
    }

    #[test]
    fn state_tokens_are_live_until_freed_and_never_reused() {
        let mut t = StateTable::default();
        let a = t.insert(snap(1.0)).unwrap();
        let b = t.insert(snap(2.0)).unwrap();
        assert_ne!(a, b);
        assert_eq!(t.get(a).unwrap().stop_time, Some(1.0));
        t.remove(a).unwrap();
        assert!(t.get(a).is_err(), "freed");
        assert!(t.remove(a).is_err(), "freed twice");
        // The slot is reused with a new generation: the old token stays dead.
        let c = t.insert(snap(3.0)).unwrap();
        assert_ne!(a, c);
        assert!(t.get(a).is_err());
        assert_eq!(t.get(c).unwrap().stop_time, Some(3.0));
        t.replace(b, snap(4.0)).unwrap();
        assert_eq!(t.get(b).unwrap().stop_time, Some(4.0));
        assert_eq!(t.len(), 2);
        // A state of another table, NULL and arbitrary values are not live here.
        let mut other = StateTable::default();
        let o = other.insert(snap(5.0)).unwrap();
        assert!(t.get(o).is_err());
        for bad in [0usize, 1, 8, usize::MAX, &t as *const _ as usize] {
            assert!(t.get(bad as *mut c_void).is_err(), "{bad:#x}");
        }
    }
}
