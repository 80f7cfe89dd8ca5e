"""A sweep folder and its result store: SQLite, with results.csv exported from it.

Why SQLite (the standard library's ``sqlite3``) and not the CSV file alone: every point's row
is written in a transaction, so an interrupted write leaves the store as it was; the point id
is the primary key, so a point can never be stored twice (a duplicated CSV row made every
rerun count "13/12 points done"); the schema is declared (``experiments.COLUMNS``), so a
renamed or swapped column cannot slip in; and reading never depends on how a spreadsheet or
an editor left a text file. ``results.csv`` stays, for people and spreadsheets: it is
exported from the store after every chunk, atomically. If it no longer matches the store
(edited, truncated, re-encoded), the next command moves it aside as
``results.csv.edited-<n>``, says so in one line, and exports it again; the store is intact.

A sweep folder made before the store existed holds only results.csv: it is imported once,
with every row checked (field count, UTF-8, header names and order against the declared
schema, point ids and keys against the sweep file, each point's settings against the ones the
sweep file gives it). A file that fails is moved aside as ``results.csv.corrupt-<n>``, its
intact rows are kept, and the one line says how many.

The folder is locked (``fcntl.flock`` on ``.hzd_mj-lock`` inside it) while a command works in
it: a second driver on the same folder, local or Ray, is refused at once.

A damaged store (not SQLite, truncated, a table missing, a row that is not the JSON object of
its point) is refused in one line that names it and the repair: move it aside, and the next
run imports results.csv's rows into a new store. A new store is made under a temporary name
and renamed once its tables exist, so an interrupted creation never leaves a store without
tables. A store another program holds locked is refused as in use; a full disk is the disk's
error (exit 5), never a traceback. The store is opened by its path, never as an SQLite URI of
an unescaped path (``#``, ``?``, ``%`` in a folder name).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sqlite3
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SpecError
from ..folders import MARKER, check_name, folder_kind, gone_error, identity, lock_file, make_folders, unlock_file, write_marker, write_new

__all__ = [
    "CSV", "LOCK", "OWN_TEMPS", "SCHEMA_VERSION", "STORE", "cell", "import_legacy_csv", "open_folder",
    "stored_rows", "SweepFolder",
]

STORE = "results.sqlite"
CSV = "results.csv"
LOCK = ".hzd_mj-lock"
SCHEMA_VERSION = 1
NEW_STORE = f".{STORE}.tmp"
OWN_TEMPS = (".sweep.json.tmp", f"{MARKER}.tmp", LOCK, MARKER, ".results.csv.tmp", NEW_STORE, f"{NEW_STORE}-journal")
"""What a sweep folder holds before its sweep.json: a folder of only these is a new sweep."""


def cell(v) -> str:
    """A value as results.csv writes it (floats exactly, by repr; numpy scalars as Python's)."""
    if type(v).__module__ == "numpy" and hasattr(v, "item"):
        v = v.item()
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


class StoreDamaged(sqlite3.DatabaseError):
    """The store opens, but what it holds is not a sweep's result store."""


def _damaged(folder: Path, why: object, flag: str | None = "--out") -> SpecError:
    """The one line for a damaged store: what is wrong, and the repair."""
    store = folder / STORE
    where = f"{flag} {folder}" if flag else str(folder)
    return SpecError(f"{where}: its {STORE} is damaged ({why}); move it aside (mv {_quoted(store)} {_quoted(store)}.damaged):"
                     f" the next run imports the rows of {CSV} into a new store and computes the rest; or choose another --out")


def _quoted(path: Path) -> str:
    import shlex

    return shlex.quote(str(path))


def _store_error(folder: Path, err: sqlite3.Error, flag: str | None = "--out") -> Exception:
    """What an SQLite error while opening or using the store means for the user: the disk's
    error (full, read-only, I/O: exit 5), a store another program holds (bad input), or damage."""
    import errno

    text = str(err)
    where = f"{flag} {folder}" if flag else str(folder)
    if isinstance(err, StoreDamaged):
        return _damaged(folder, text, flag)
    if "locked" in text or "busy" in text:
        return SpecError(f"{where}: its {STORE} is locked by another program ({text}); close that program (an sqlite3"
                         " shell, a viewer) and run the command again")
    for words, code in (("disk is full", errno.ENOSPC), ("disk I/O error", errno.EIO), ("readonly", errno.EROFS),
                        ("read-only", errno.EROFS), ("unable to open", errno.EACCES)):
        if words in text:
            return OSError(code, f"{text} (SQLite)", str(folder / STORE))
    return _damaged(folder, text, flag)


JOURNAL_MAGIC = bytes.fromhex("d9d505f920a163d7")
"""How SQLite's rollback journal begins once it counts (zeros before SQLite has synced it)."""
COMPANIONS = (f"{STORE}-journal", f"{STORE}-wal", f"{STORE}-shm")
"""The files SQLite keeps beside a database: it rolls a hot journal back and deletes it, and
folds a WAL file in and deletes it, whatever they hold."""


def _check_companions(folder: Path, flag: str | None = "--out") -> bool:
    """One-line SpecError when a file at one of SQLite's names beside the store is not SQLite's
    own (SQLite would delete it): a rollback journal must be a regular file that is empty or
    begins with SQLite's header (or its zeros); hzd_mj's store never uses WAL, so a ``-wal`` or
    ``-shm`` file is never its. Returns whether a journal with SQLite's header is there (a
    transaction a killed sweep left, which SQLite rolls back when the store is next opened for
    writing, or a live sweep's, which SQLite leaves alone)."""
    import stat

    where = f"{flag} {folder}" if flag else str(folder)
    journal = False
    for name in COMPANIONS:
        try:
            fd = os.open(folder / name, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
        except FileNotFoundError:
            continue
        except OSError:
            raise SpecError(f"{where}: {name} is not a regular file (a link?); SQLite would write through it or delete it:"
                            " move it away") from None
        try:
            st, head = os.fstat(fd), os.read(fd, len(JOURNAL_MAGIC))
        finally:
            os.close(fd)
        ours = stat.S_ISREG(st.st_mode) and st.st_nlink == 1 and (not head or head in (JOURNAL_MAGIC, bytes(len(JOURNAL_MAGIC))))
        if name.endswith("-journal") and ours:
            journal = journal or head == JOURNAL_MAGIC  # (zeros: a journal SQLite never synced, not hot)
            continue
        what = ("which does not begin as SQLite's rollback journal does" if name.endswith("-journal") else
                "which hzd_mj's store never has (it does not use SQLite's WAL mode)")
        raise SpecError(f"{where}: holds {name}, {what}; SQLite would delete it when the store is opened, and hzd_mj never"
                        " removes a file it cannot prove is its own: move it away (or close the program that uses the store)")
    return journal


def _decoded(point_id: int, key: str, text: str) -> dict:
    """A stored row's JSON: an object of strings naming its own point, or StoreDamaged."""
    try:
        row = json.loads(text)
    except (TypeError, ValueError):
        raise StoreDamaged(f"point {point_id}'s row is not JSON") from None
    if not isinstance(row, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in row.items()):
        raise StoreDamaged(f"point {point_id}'s row is not an object of strings")
    if row.get("point_id") != str(point_id) or row.get("key") != key:
        raise StoreDamaged(f"point {point_id}'s row does not name its point (point_id and key missing or different)")
    return row


def _read_rows(db: sqlite3.Connection) -> list[dict[str, str]]:
    return [_decoded(pid, key, text) for pid, key, text in db.execute("SELECT point_id, key, row FROM points ORDER BY point_id")]


def _check_tables(db: sqlite3.Connection) -> None:
    """The store's tables are the ones this module makes, with their columns."""
    tables = {name for (name,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not tables:
        raise StoreDamaged("it holds no tables: empty or truncated")
    for table, columns in (("meta", ["name", "value"]), ("points", ["point_id", "key", "mujoco_version", "row"])):
        if table not in tables:
            raise StoreDamaged(f"no {table} table")
        found = [c[1] for c in db.execute(f"PRAGMA table_info({table})")]
        if found != columns:
            raise StoreDamaged(f"the {table} table has the columns {found}, not {columns}")


def _create_store(out: Path, kind: str) -> None:
    """A new, empty store with its tables, made under a temporary name and renamed into place."""
    tmp = out / NEW_STORE
    journal = out / f"{NEW_STORE}-journal"
    if journal.exists() or journal.is_symlink():
        raise SpecError(f"{journal}: a file is in the way at hzd_mj's temporary name; hzd_mj never writes through or removes"
                        " a file it did not create: move it away")
    try:  # claimed exclusively, never through a link: SQLite then makes its database in the empty file
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666))
    except FileExistsError:
        raise SpecError(f"{tmp}: a file is in the way at hzd_mj's temporary name; hzd_mj never writes through or removes"
                        " a file it did not create: move it away") from None
    try:
        db = sqlite3.connect(tmp, isolation_level=None, timeout=0)
        try:
            db.execute("PRAGMA journal_mode=DELETE")
            db.execute("BEGIN IMMEDIATE")
            db.execute("CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL)")
            db.execute("CREATE TABLE points (point_id INTEGER PRIMARY KEY, key TEXT NOT NULL,"
                       " mujoco_version TEXT NOT NULL, row TEXT NOT NULL)")
            db.execute("INSERT INTO meta VALUES ('schema_version', ?), ('kind', ?)", (str(SCHEMA_VERSION), kind))
            db.execute("COMMIT")
        finally:
            db.close()
        os.replace(tmp, out / STORE)
    except BaseException:
        for leftover in (tmp, out / f"{NEW_STORE}-journal"):
            try:
                os.unlink(leftover)
            except OSError:
                pass
        raise


def _aside(path: Path, tag: str) -> Path:
    k = 1
    while True:
        target = path.with_name(f"{path.name}.{tag}-{k}")
        if not target.exists():
            os.rename(path, target)
            return target
        k += 1


@dataclass
class SweepFolder:
    """An open, locked sweep folder: its store, and what it said while opening."""

    path: Path  # the sweep folder
    db: sqlite3.Connection  # the store (autocommit; writes in explicit transactions)
    kind: str  # the experiment's kind
    lock_fd: int  # the descriptor holding the folder's lock (``folders.lock_file``)
    notes: list[str] = field(default_factory=list)
    created: list[Path] = field(default_factory=list)  # folders this command made (removed if it stores nothing)
    ident: tuple[int, int] | None = None  # the folder's (device, inode) when opened: ``gone``

    def gone(self):
        """OutputGone when the folder was removed or replaced since it was opened (SQLite goes on
        writing into a removed store without a word), else None."""
        return gone_error(self.path, self.ident)

    @staticmethod
    def open(*args, **kwargs) -> "SweepFolder":
        """``open_folder``."""
        return open_folder(*args, **kwargs)

    def _check_points(self, points: dict[int, str]) -> None:
        """Every stored point is one this sweep file gives (always so when sweep.json's digest
        matches; a store edited by hand is refused)."""
        stale = [pid for pid, key in self.db.execute("SELECT point_id, key FROM points") if points.get(pid) != key]
        if stale:
            raise SpecError(f"--out {self.path}: stores {len(stale)} points that this sweep file does not give; choose another --out")

    # ------------------------------------------------------------------ rows

    def _insert(self, rows: list[dict]) -> None:
        try:
            self.db.execute("BEGIN IMMEDIATE")
            try:
                for r in rows:
                    self.db.execute("INSERT INTO points VALUES (?, ?, ?, ?)",
                                    (int(r["point_id"]), str(r["key"]), str(r.get("mujoco_version") or "unknown"), json.dumps(r)))
                self.db.execute("COMMIT")
            except BaseException:
                if self.db.in_transaction:  # SQLite has already rolled back after a full disk
                    self.db.execute("ROLLBACK")
                raise
        except sqlite3.Error as err:
            raise _store_error(self.path, err) from None

    def rows(self) -> list[dict[str, str]]:
        """Every stored row (cells as strings, as in results.csv), by point id."""
        try:
            return _read_rows(self.db)
        except sqlite3.Error as err:
            raise _store_error(self.path, err) from None

    def add(self, rows: list[dict]) -> None:
        """Store finished rows (one transaction), then export results.csv."""
        try:
            self._insert([{k: cell(v) if not isinstance(v, str) else v for k, v in r.items()} for r in rows])
            self.created = []  # the folder now holds results: never removed
            self.export()
        except Exception:
            gone = self.gone()  # SQLite: "attempt to write a readonly database" (its file was removed)
            if gone is not None:
                raise gone from None
            raise
        gone = self.gone()
        if gone is not None:  # the rows went into a store nobody can open again
            raise gone

    def columns(self, rows: list[dict]) -> list[str]:
        """The CSV header for ``rows``: the declared columns of the kind that occur, in order, then any others sorted."""
        from .experiments import COLUMNS

        present = {k for r in rows for k in r}
        declared = [c for c in COLUMNS[self.kind] if c in present]
        return declared + sorted(present - set(declared))

    def export_text(self) -> str:
        """results.csv's text from the store (every row, by point id; missing cells empty)."""
        rows = self.rows()
        cols = self.columns(rows)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in cols})
        return buf.getvalue()

    def export(self) -> None:
        """Write results.csv from the store (``export_text``, atomically through a temporary file)."""
        write_new(self.path / CSV, self.export_text().encode("utf-8"))

    def close(self, keep: bool = True) -> None:
        """Release the folder. ``keep=False`` after a failure: a folder this command created and
        that stores no result is removed again (with the parents it made)."""
        try:
            rows = self.db.execute("SELECT COUNT(*) FROM points").fetchone()[0]
        except sqlite3.Error:
            rows = 1  # unknown: keep the folder
        self.db.close()
        unlock_file(self.path / LOCK, self.lock_fd)
        if not keep and rows == 0 and self.created and self.created[-1] == self.path:
            _remove_new_folder(self.path, self.created)


def open_folder(out: Path, record: dict, kind: str, points: dict[int, str], settings: dict[int, dict] | None = None,
         flag: str = "--out", engine: str | None = None) -> "SweepFolder":
    """Create or reopen the sweep folder ``out`` for the sweep ``record`` (sweep.json's content).

    ``points``: point id -> key of every point of the sweep file; ``settings``: point id ->
    its settings columns (as ``cell`` strings), to check an imported results.csv against.
    ``engine``: the running MuJoCo version; a folder whose points another version computed
    is refused. Every refusal is a one-line SpecError before any point is computed or any
    file is moved.

    Args:
      out: the sweep folder (made, with its parents, when missing).
      record: sweep.json's content (its ``digest`` must match a reopened folder's).
      kind: the experiment's kind (the store's declared schema, ``experiments.COLUMNS``).
      points: point id -> key.
      settings: point id -> settings columns, or None.
      flag: the option the messages name.
      engine: the running MuJoCo version, or None (not checked).
    Returns:
      The open, locked ``SweepFolder`` (``notes``: what opening it found).
    """
    out = Path(out)
    check_name(out, flag)
    if out.is_symlink():
        raise SpecError(f"{flag} {out}: is a symbolic link; give the real folder's path")
    if out.exists() and not out.is_dir():
        raise SpecError(f"{flag} {out}: exists and is not a folder; choose another path")
    created: list[Path] = []
    if out.exists():
        found = folder_kind(out)
        if found is None:
            names = {e.name for e in os.scandir(out)}
            if names - set(OWN_TEMPS):
                raise SpecError(f"{flag} {out}: exists and is not a sweep folder; choose another --out")
        elif found != "sweep":
            raise SpecError(f"{flag} {out}: is a {found} folder, not a sweep folder; choose another --out")
    else:
        probe = out
        while not probe.exists():
            created.append(probe)
            probe = probe.parent
        if not probe.is_dir():
            raise SpecError(f"{flag} {out}: {probe} is a file, so the sweep folder cannot be made there")
        try:
            created = make_folders(created[::-1])  # only the ones made here, outermost first
        except OSError as err:
            raise SpecError(f"{flag} {out}: cannot create the folder: {err.strerror} (errno {err.errno})") from None
    try:
        fd = lock_file(out / LOCK)
    except OSError as err:
        _remove_created(created)
        raise SpecError(f"{flag} {out}: cannot write in the folder: {err.strerror} (errno {err.errno})") from None
    if fd < 0:
        raise SpecError(f"{flag} {out}: another hzd_mj sweep is working in this folder; wait for it (one driver at a time)")
    try:
        folder = _open_locked(out, record, kind, points, settings, fd, flag, engine)
    except BaseException:
        unlock_file(out / LOCK, fd)
        if created and created[-1] == out:  # (a full disk after the marker: nothing of this sweep is left)
            _remove_new_folder(out, created)
        else:
            _remove_created(created)
        raise
    folder.created = created
    folder.ident = identity(out)
    return folder

def _open_locked(out, record, kind, points, settings, fd, flag, engine) -> "SweepFolder":
    meta = out / "sweep.json"
    if meta.is_file() and not meta.is_symlink():
        try:
            old = json.loads(meta.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise SpecError(f"{flag} {out}: its sweep.json is unreadable; move the folder aside or choose another --out") from None
        if not isinstance(old, dict) or old.get("digest") != record.get("digest"):
            raise SpecError(f"{flag} {out}: holds a different sweep ({old.get('sweep_file') if isinstance(old, dict) else '?'});"
                            " choose another --out or move that folder aside")
    elif meta.exists() or meta.is_symlink():
        raise SpecError(f"{flag} {out}: its sweep.json is not a regular file; move the folder aside")
    csv_path = out / CSV
    if csv_path.is_symlink() or (csv_path.exists() and not csv_path.is_file()):
        raise SpecError(f"{flag} {out}: its {CSV} is not a regular file (a folder or a link); move it away, the store keeps the results")
    store = out / STORE
    if store.is_symlink() or (store.exists() and not store.is_file()):
        raise SpecError(f"{flag} {out}: its {STORE} is not a regular file; move it away")
    _check_companions(out, flag)
    write_marker(out, "sweep")
    if not meta.is_file():
        write_new(meta, (json.dumps(record, indent=2) + "\n").encode("utf-8"))
    fresh = not store.exists()
    db = None
    try:
        if fresh:
            _create_store(out, kind)
        db = sqlite3.connect(store, isolation_level=None, timeout=0)
        db.execute("PRAGMA journal_mode=DELETE")
        _check_tables(db)
        version = db.execute("SELECT value FROM meta WHERE name = 'schema_version'").fetchone()
        if version is None:
            raise StoreDamaged("no schema_version in its meta table")
        if version[0] != str(SCHEMA_VERSION):
            raise SpecError(f"{flag} {out}: its {STORE} has schema version {version[0]}, this hzd_mj writes"
                            f" {SCHEMA_VERSION}; use a new --out")
        if db.execute("PRAGMA quick_check").fetchone()[0] != "ok":
            raise StoreDamaged("quick_check failed")
        _read_rows(db)  # every row decodes and names its point
        engines = sorted({v for (v,) in db.execute("SELECT DISTINCT mujoco_version FROM points")})
        n = db.execute("SELECT COUNT(*) FROM points").fetchone()[0]
    except BaseException as err:
        if db is not None:
            db.close()
        if isinstance(err, sqlite3.Error):
            raise _store_error(out, err, flag) from None
        raise
    folder = SweepFolder(out, db, kind, fd)
    try:
        folder._check_points(points)
    except BaseException:
        db.close()
        raise
    if engine is not None and engines and engines != [engine]:
        db.close()
        raise SpecError(f"{flag} {out}: its {n} finished points were computed with MuJoCo {', '.join(engines)}, and this"
                        f" is MuJoCo {engine}; resume it with that version, or choose another --out")
    if fresh and csv_path.is_file():
        import_legacy_csv(folder, points, settings or {})
    elif csv_path.is_file() and csv_path.read_bytes() != folder.export_text().encode("utf-8"):
        moved = _aside(csv_path, "edited")
        folder.notes.append(f"{csv_path} did not match the result store (edited or damaged): moved aside as"
                            f" {moved.name}; {CSV} is written again from the store")
    if folder.db.execute("SELECT COUNT(*) FROM points").fetchone()[0]:
        folder.export()  # results.csv again, if it was moved aside
    return folder


def import_legacy_csv(folder: "SweepFolder", points: dict[int, str], settings: dict[int, dict]) -> None:
    """Import a results.csv written before the store existed, checking every row.

    Args:
      folder: the open folder (its new, empty store).
      points: point id -> key of every point of the sweep file.
      settings: point id -> its settings columns (``cell`` strings).
    Intact rows are stored; a damaged file is moved aside as ``results.csv.corrupt-<n>``;
    ``folder.notes`` gets one line either way.
    """
    from .experiments import COLUMNS

    path = folder.path / CSV
    data = path.read_bytes()
    problems: list[str] = []
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        problems.append(f"not UTF-8 at byte {err.start}")
        text = data.decode("utf-8", errors="replace")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # a torn last line of an interrupted write
    reader = csv.reader(io.StringIO(text))
    header = next(reader, [])
    declared = COLUMNS[folder.kind]
    if len(set(header)) != len(header):
        problems.append("a column name appears twice in the header")
    unknown = [h for h in header if h not in declared]
    if unknown:
        problems.append(f"unknown columns {unknown[:3]}")
    known = [h for h in header if h in declared]
    if known != [c for c in declared if c in known]:
        problems.append("the header's columns are out of order (renamed or swapped)")
    header_ok = not unknown and len(set(header)) == len(header) and header[:2] == ["point_id", "key"] and known == [
        c for c in declared if c in known]
    rows, seen = [], set()
    for n, fields in enumerate(reader, start=2):
        if len(fields) != len(header):
            problems.append(f"line {n} has {len(fields)} fields, the header {len(header)}")
            continue
        if not header_ok:
            continue
        row = dict(zip(header, fields))
        if not row["point_id"].isdigit() or int(row["point_id"]) not in points:
            problems.append(f"line {n}: point_id {row['point_id']!r} is not a point of this sweep")
            continue
        pid = int(row["point_id"])
        if row["key"] != points[pid]:
            problems.append(f"line {n}: point {pid}'s key is not this sweep's")
            continue
        if pid in seen:
            problems.append(f"line {n}: point {pid} appears twice")
            continue
        expect = settings.get(pid, {})
        if any(row.get(c) != v for c, v in expect.items() if c in row) or any(c not in row for c in expect):
            problems.append(f"line {n}: point {pid}'s settings columns are not the sweep file's (swapped or edited)")
            continue
        if "\ufffd" in "".join(fields):
            continue  # a row with bytes that were not UTF-8 is recomputed
        seen.add(pid)
        rows.append(row)
    folder._insert(rows)
    if problems:
        moved = _aside(path, "corrupt")
        folder.notes.append(f"{path} was damaged ({problems[0]}{'; ' + str(len(problems) - 1) + ' more problems' if len(problems) > 1 else ''}):"
                          f" moved aside as {moved.name}; its {len(rows)} intact rows are kept, the others will be computed again")
    else:
        folder.notes.append(f"{path}: imported {len(rows)} rows into {STORE}")


NEW_FOLDER_FILES = (MARKER, f"{MARKER}.tmp", "sweep.json", ".sweep.json.tmp", STORE, f"{STORE}-journal", NEW_STORE,
                    f"{NEW_STORE}-journal", CSV, ".results.csv.tmp")
"""What a new sweep folder holds before its first point is stored: all of it this command's."""


def _remove_new_folder(out: Path, created: list[Path]) -> None:
    """Remove the sweep folder ``out`` this command made and stored nothing in: its own files by
    name (anything else, put there meanwhile, keeps the folder), then the folders it made."""
    for name in NEW_FOLDER_FILES:
        try:
            os.unlink(out / name)
        except OSError:
            pass
    _remove_created(created)


def _remove_created(created: list[Path]) -> None:
    """Remove, innermost first, the (empty) folders a command made."""
    for p in sorted(created, key=lambda p: len(p.parts), reverse=True):
        try:
            os.rmdir(p)
        except OSError:
            break


def _roll_back(store: Path) -> None:
    """Open the store for writing once, so that SQLite rolls back the transaction a killed sweep
    left in its journal (a read-only connection cannot, and fails "attempt to write a readonly
    database"); a live writer's journal is not hot, and SQLite leaves it alone."""
    db = sqlite3.connect(store, isolation_level=None, timeout=0)
    try:
        db.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
    finally:
        db.close()


def stored_rows(folder: Path) -> list[dict]:
    """The finished rows of a sweep folder (cells as strings): from its result store, or from
    results.csv in a folder made before the store (malformed lines are skipped)."""
    store = folder / STORE
    if store.is_file() and not store.is_symlink():
        from urllib.parse import quote

        if _check_companions(folder, None):  # a killed sweep's transaction: rolled back by a writer's open (under the lock)
            try:
                _roll_back(store)
            except sqlite3.Error as err:
                raise _store_error(folder, err, None) from None
        try:  # read-only, through a URI whose path is escaped (a folder named "a#b", "q?x" or "50%")
            db = sqlite3.connect(f"file:{quote(os.fsencode(store.resolve()))}?mode=ro", uri=True, timeout=0)
            try:
                _check_tables(db)
                return _read_rows(db)
            finally:
                db.close()
        except sqlite3.Error as err:
            raise _store_error(folder, err, None) from None
    path = folder / CSV
    if not path.is_file() or path.is_symlink():
        return []
    text = path.read_bytes().decode("utf-8", errors="replace")
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = list(csv.DictReader(io.StringIO(text)))
    seen, out = set(), []
    for r in rows:
        if r.get("point_id", "").isdigit() and None not in r.values() and None not in r and r["point_id"] not in seen:
            seen.add(r["point_id"])
            out.append(r)
    return out
