//! Reads of many rows through SQLite's C API, on a connection of the sqlx pool.
//!
//! sqlx hands each row from its worker thread to the async side over a channel and
//! copies every value into an allocated row: several microseconds a row, which is most
//! of the cost of reading a track's points or an export's frames. For those reads this
//! module borrows a pooled connection's handle (`lock_handle`, sqlx's own escape hatch),
//! prepares the statement, steps it and reads the columns in place: a fraction of a
//! microsecond a row. The rows are read on the calling task's thread, so each read is
//! bounded by its query (one track, or a window of frames).
//!
//! The `unsafe` is confined here: a statement lives inside [`Store::raw_rows`] only, is
//! finalized on every path, and a [`RawRow`] cannot outlive the step it reads.

use super::query::StoredPair;
use super::{Store, StoreError};
use crate::dataset::{InteractionPair, RoadPosition, Track, TrackPoint};
use crate::types::{LaneId, RecordingId, SectionId, TrackId};
use libsqlite3_sys as ffi;
use std::ffi::{CStr, c_int};
use std::ptr::{NonNull, null_mut};

/// A value bound to a statement's parameter.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bind<'a> {
    I64(i64),
    F64(f64),
    Text(&'a str),
    Null,
}

impl<'a> Bind<'a> {
    pub fn opt_i64(v: Option<i64>) -> Bind<'a> {
        v.map_or(Bind::Null, Bind::I64)
    }

    pub fn opt_f64(v: Option<f64>) -> Bind<'a> {
        v.map_or(Bind::Null, Bind::F64)
    }

    pub fn opt_text(v: Option<&'a str>) -> Bind<'a> {
        v.map_or(Bind::Null, Bind::Text)
    }
}

/// The current row of a statement being stepped.
/// Column numbers count from `base`, so that a reader of one table's columns reads them
/// wherever a join puts them ([`RawRow::columns_after`]).
pub(crate) struct RawRow<'s> {
    stmt: NonNull<ffi::sqlite3_stmt>,
    base: c_int,
    _step: std::marker::PhantomData<&'s ()>,
}

impl RawRow<'_> {
    /// The same row with column 0 at column `first`.
    pub fn columns_after(&self, first: c_int) -> RawRow<'_> {
        RawRow {
            stmt: self.stmt,
            base: self.base + first,
            _step: std::marker::PhantomData,
        }
    }

    fn null(&self, col: c_int) -> bool {
        // SAFETY: `stmt` is a live statement positioned on a row (see `raw_rows`).
        unsafe { ffi::sqlite3_column_type(self.stmt.as_ptr(), self.base + col) == ffi::SQLITE_NULL }
    }

    pub fn i64(&self, col: c_int) -> i64 {
        // SAFETY: as above; an out-of-range column reads as 0.
        unsafe { ffi::sqlite3_column_int64(self.stmt.as_ptr(), self.base + col) }
    }

    pub fn f64(&self, col: c_int) -> f64 {
        // SAFETY: as above.
        unsafe { ffi::sqlite3_column_double(self.stmt.as_ptr(), self.base + col) }
    }

    pub fn opt_i64(&self, col: c_int) -> Option<i64> {
        (!self.null(col)).then(|| self.i64(col))
    }

    pub fn opt_f64(&self, col: c_int) -> Option<f64> {
        (!self.null(col)).then(|| self.f64(col))
    }

    /// A TEXT column, `None` when NULL.
    pub fn opt_text(&self, col: c_int) -> Result<Option<&str>, StoreError> {
        if self.null(col) {
            return Ok(None);
        }
        // SAFETY: as above; the text stays valid until the next step or column call on
        // this column, and the borrow of `self` ends before either.
        let bytes = unsafe {
            let p = ffi::sqlite3_column_text(self.stmt.as_ptr(), self.base + col);
            let n = ffi::sqlite3_column_bytes(self.stmt.as_ptr(), self.base + col);
            if p.is_null() {
                &[][..]
            } else {
                std::slice::from_raw_parts(p, n.max(0) as usize)
            }
        };
        std::str::from_utf8(bytes)
            .map(Some)
            .map_err(|e| StoreError::Invalid(format!("column {col} is not UTF-8: {e}")))
    }

    /// A TEXT column parsed, naming `what` in the error.
    pub fn parse<T: std::str::FromStr>(&self, col: c_int, what: &str) -> Result<T, StoreError>
    where
        T::Err: std::fmt::Display,
    {
        self.opt_parse(col, what)?
            .ok_or_else(|| StoreError::Invalid(format!("{what} is NULL")))
    }

    /// A nullable TEXT column parsed.
    pub fn opt_parse<T: std::str::FromStr>(
        &self,
        col: c_int,
        what: &str,
    ) -> Result<Option<T>, StoreError>
    where
        T::Err: std::fmt::Display,
    {
        self.opt_text(col)?
            .map(|s| {
                s.parse()
                    .map_err(|e| StoreError::Invalid(format!("{what} {s:?}: {e}")))
            })
            .transpose()
    }
}

/// The columns of `track_points` that [`point_from_raw`] reads, in its order; a query
/// selects them first (prefixed with the table's alias when it joins).
macro_rules! point_columns {
    ($p:literal) => {
        concat!(
            $p,
            "track_id, ",
            $p,
            "frame, ",
            $p,
            "x_m, ",
            $p,
            "y_m, ",
            $p,
            "vx_mps, ",
            $p,
            "vy_mps, ",
            $p,
            "ax_mps2, ",
            $p,
            "ay_mps2, ",
            $p,
            "heading_rad, ",
            $p,
            "section_id, ",
            $p,
            "lane_id, ",
            $p,
            "s_m, ",
            $p,
            "d_m, ",
            $p,
            "interpolated"
        )
    };
}
pub(crate) use point_columns;

/// A point from the row's columns [`point_columns!`] (from column 0).
pub(crate) fn point_from_raw(r: &RawRow<'_>) -> Result<TrackPoint, StoreError> {
    Ok(point_at(r))
}

fn point_at(r: &RawRow<'_>) -> TrackPoint {
    let road = r.opt_i64(9).map(|section| RoadPosition {
        section_id: SectionId(section as u32),
        lane_id: LaneId(r.opt_i64(10).unwrap_or(0) as u32),
        s_m: r.opt_f64(11).unwrap_or(0.0),
        d_m: r.opt_f64(12).unwrap_or(0.0),
    });
    TrackPoint {
        track_id: TrackId(r.i64(0)),
        frame: r.i64(1) as u32,
        x_m: r.f64(2),
        y_m: r.f64(3),
        vx_mps: r.f64(4),
        vy_mps: r.f64(5),
        ax_mps2: r.f64(6),
        ay_mps2: r.f64(7),
        heading_rad: r.f64(8),
        road,
        interpolated: r.i64(13) != 0,
    }
}

/// How many columns [`point_columns!`] names: a join's next table starts there.
pub(crate) const POINT_COLUMN_COUNT: c_int = 14;

/// The columns of `tracks` that [`track_from_raw`] reads, in its order.
macro_rules! track_columns {
    ($p:literal) => {
        concat!(
            $p,
            "track_id, ",
            $p,
            "class, ",
            $p,
            "length_m, ",
            $p,
            "width_m, ",
            $p,
            "first_frame, ",
            $p,
            "last_frame, ",
            $p,
            "maneuver, ",
            $p,
            "entry_section, ",
            $p,
            "exit_section"
        )
    };
}
pub(crate) use track_columns;

/// A track summary from the row's columns [`track_columns!`] (from column 0).
pub(crate) fn track_from_raw(r: &RawRow<'_>) -> Result<Track, StoreError> {
    Ok(Track {
        track_id: TrackId(r.i64(0)),
        class: r.parse(1, "tracks.class")?,
        length_m: r.f64(2),
        width_m: r.f64(3),
        first_frame: r.i64(4) as u32,
        last_frame: r.i64(5) as u32,
        maneuver: r.opt_parse(6, "tracks.maneuver")?,
        entry_section: r.opt_i64(7).map(|s| SectionId(s as u32)),
        exit_section: r.opt_i64(8).map(|s| SectionId(s as u32)),
    })
}

/// The columns of `pairs` that [`pair_from_raw`] reads, in its order.
macro_rules! pair_columns {
    ($p:literal) => {
        concat!(
            $p,
            "id, ",
            $p,
            "recording_id, ",
            $p,
            "kind, ",
            $p,
            "track_a, ",
            $p,
            "track_b, ",
            $p,
            "conflict_x_m, ",
            $p,
            "conflict_y_m, ",
            $p,
            "first_through, ",
            $p,
            "pet_s"
        )
    };
}
pub(crate) use pair_columns;

/// A stored pair from the row's columns [`pair_columns!`] (from column 0).
pub(crate) fn pair_from_raw(r: &RawRow<'_>) -> Result<StoredPair, StoreError> {
    Ok(StoredPair {
        id: r.i64(0),
        recording_id: RecordingId(r.i64(1)),
        pair: InteractionPair {
            kind: r.parse(2, "pairs.kind")?,
            track_a: TrackId(r.i64(3)),
            track_b: TrackId(r.i64(4)),
            conflict_x_m: r.f64(5),
            conflict_y_m: r.f64(6),
            first_through: TrackId(r.i64(7)),
            pet_s: r.f64(8),
        },
    })
}

/// Finalizes a statement when dropped.
struct Statement(NonNull<ffi::sqlite3_stmt>);

impl Drop for Statement {
    fn drop(&mut self) {
        // SAFETY: the statement was prepared and is finalized once, here.
        unsafe {
            ffi::sqlite3_finalize(self.0.as_ptr());
        }
    }
}

/// The connection's last error as a `StoreError`.
fn error(db: *mut ffi::sqlite3, what: &str, rc: c_int) -> StoreError {
    // SAFETY: `db` is the open connection; sqlite3_errmsg returns a NUL-terminated
    // string owned by it, copied here before any other call.
    let msg = unsafe { CStr::from_ptr(ffi::sqlite3_errmsg(db)) }
        .to_string_lossy()
        .into_owned();
    StoreError::Sql(sqlx::Error::Protocol(format!(
        "{what}: {msg} (SQLite code {rc})"
    )))
}

impl Store {
    /// Runs `sql` with `binds` and maps every row with `row`, in the order SQLite gives.
    pub(crate) async fn raw_rows<T>(
        &self,
        sql: &str,
        binds: &[Bind<'_>],
        mut row: impl FnMut(&RawRow<'_>) -> Result<T, StoreError>,
    ) -> Result<Vec<T>, StoreError> {
        let mut conn = self.pool.acquire().await?;
        let mut handle = conn.lock_handle().await?;
        let db = handle.as_raw_handle().as_ptr();
        let mut stmt = null_mut();
        let len = c_int::try_from(sql.len())
            .map_err(|_| StoreError::Invalid("a statement over 2 GiB".into()))?;
        // SAFETY: `db` is an open connection held exclusively through `handle` for the
        // rest of this function (no await follows); SQLite reads `len` bytes of `sql`.
        let rc =
            unsafe { ffi::sqlite3_prepare_v2(db, sql.as_ptr().cast(), len, &mut stmt, null_mut()) };
        if rc != ffi::SQLITE_OK {
            return Err(error(db, "preparing a read", rc));
        }
        let stmt = Statement(
            NonNull::new(stmt).ok_or_else(|| error(db, "preparing an empty statement", rc))?,
        );
        for (i, b) in binds.iter().enumerate() {
            let index = i as c_int + 1;
            // SAFETY: the statement is live and `index` one of its parameters (SQLite
            // checks the range and answers SQLITE_RANGE otherwise).
            let st = stmt.0.as_ptr();
            let rc = match *b {
                Bind::I64(v) => unsafe { ffi::sqlite3_bind_int64(st, index, v) },
                Bind::F64(v) => unsafe { ffi::sqlite3_bind_double(st, index, v) },
                Bind::Null => unsafe { ffi::sqlite3_bind_null(st, index) },
                // SQLITE_TRANSIENT: SQLite copies the text before this returns.
                Bind::Text(t) => {
                    let n = c_int::try_from(t.len())
                        .map_err(|_| StoreError::Invalid("a parameter over 2 GiB".into()))?;
                    unsafe {
                        ffi::sqlite3_bind_text(
                            st,
                            index,
                            t.as_ptr().cast(),
                            n,
                            ffi::SQLITE_TRANSIENT(),
                        )
                    }
                }
            };
            if rc != ffi::SQLITE_OK {
                return Err(error(db, "binding a parameter", rc));
            }
        }
        let mut out = Vec::new();
        loop {
            // SAFETY: the statement is live; stepping it is what it is for.
            match unsafe { ffi::sqlite3_step(stmt.0.as_ptr()) } {
                ffi::SQLITE_ROW => out.push(row(&RawRow {
                    stmt: stmt.0,
                    base: 0,
                    _step: std::marker::PhantomData,
                })?),
                ffi::SQLITE_DONE => break,
                rc => return Err(error(db, "reading rows", rc)),
            }
        }
        drop(stmt);
        drop(handle);
        Ok(out)
    }
}
