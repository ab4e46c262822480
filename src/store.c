/*
 * store.c - the SQLite store of runs (see store.h).
 *
 * Every statement is prepared once in store_open (SQLITE_PREPARE_PERSISTENT)
 * and reset after each use; SQLite's codes become negative errnos in
 * store_fail, the one place that reads sqlite3_errmsg.
 */
#include "store_int.h"
#include "log.h"
#include "schema.h"

#include <errno.h>
#include <math.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#define STORE_APP_ID 0x494d5044	/* 'IMPD' */
/*
 * A writer's page cache, in KiB (SQLite's negative cache_size), set when a
 * new file gets its page size and again on every read-write open: with the
 * second alone, a new store's peak memory stayed 1.5 MiB higher (measured,
 * README Performance).
 */
#define WRITER_CACHE "-512"


static const char *const sql[Q_COUNT] = {
	[Q_RUN_INS] = "INSERT INTO runs (parent_run_id, wheel, started_at, source, source_sha256,"
		      " sample_rate, block, frames, window, exp_decay_per_s, force_window_s,"
		      " averages_target, accepted, rejected, config, program_version, operator, notes,"
		      " recording, stored_at, uuid, stand) VALUES (?,?,?,?,?,?,?,?,?,?,?,?,0,0,?,?,?,?,?,?,?,?)",
	[Q_RUN_FIN] = "UPDATE runs SET accepted = ?, rejected = ? WHERE id = ?",
	[Q_CHAN_INS] = "INSERT INTO channels VALUES (?,?,?,?,?,?,?,?,?)",
	[Q_HIT_INS] = "INSERT INTO hits VALUES (?,?,?,?,?,?,?,?,?,?)",
	[Q_HITCH_INS] = "INSERT INTO hit_channels VALUES (?,?,?,?)",
	[Q_SPEC_INS] = "INSERT INTO spectra (run_id, channel, quantity, df_hz, unit) VALUES (?,?,?,?,?)",
	[Q_LINE_INS] = "INSERT INTO spectrum_bins VALUES (?,?,?,?,?,?)",
	[Q_PEAK_INS] = "INSERT INTO peaks VALUES (?,?,?,?,?,?,?,?)",
	[Q_PRED_INS] = "INSERT INTO predictions VALUES (?,?,?,?,?,?)",
	[Q_REC_INS] = "INSERT INTO hit_records VALUES (?,?,?,?)",
	[Q_GAP_INS] = "INSERT INTO gaps VALUES (?,?,?,?)",
	[Q_GAP_CNT] = "SELECT count(*) FROM gaps WHERE run_id = ?",
	[Q_MODE_INS] = "INSERT INTO modes VALUES (?,?,?,?,?,?,?)",
	[Q_SHAPE_INS] = "INSERT INTO mode_shapes VALUES (?,?,?,?,?)",
	[Q_MFIT_INS] = "INSERT INTO mode_fits VALUES (?,?,?)",
	[Q_STAB_INS] = "INSERT INTO stability VALUES (?,?,?,?,?)",
	[Q_MODE_SEL] = "SELECT n, frequency_hz, damping_ratio, stable_orders, mpc, source FROM modes"
		       " WHERE run_id = ? ORDER BY n",
	[Q_SHAPE_SEL] = "SELECT s.channel, s.magnitude, s.phase_deg FROM mode_shapes s JOIN channels c"
			" ON c.run_id = s.run_id AND c.name = s.channel"
			" WHERE s.run_id = ? AND s.n = ? ORDER BY c.position",
	[Q_MFIT_SEL] = "SELECT f.channel, f.fit FROM mode_fits f JOIN channels c"
		       " ON c.run_id = f.run_id AND c.name = f.channel WHERE f.run_id = ? ORDER BY c.position",
	[Q_STAB_SEL] = "SELECT model_order, frequency_hz, damping_ratio, status FROM stability"
		       " WHERE run_id = ? ORDER BY model_order, frequency_hz",
#define RUN_COLS "id, ifnull(parent_run_id, 0), wheel, started_at, source, ifnull(source_sha256, ''), " \
		 "sample_rate, block, frames, window, exp_decay_per_s, force_window_s, " \
		 "averages_target, accepted, rejected, program_version, ifnull(operator, ''), " \
		 "ifnull(notes, ''), ifnull(recording, ''), ifnull(stored_at, started_at), ifnull(uuid, ''), " \
		 "ifnull(stand, '')"
	[Q_RUN_ALL] = "SELECT " RUN_COLS " FROM runs"
		      " WHERE (?1 IS NULL OR wheel = ?1) AND (?2 IS NULL OR started_at >= ?2)"
		      " AND (?3 IS NULL OR started_at <= ?3) AND (?4 IS NULL OR instr(source, ?4) > 0)"
		      " ORDER BY stored_at, id",
	[Q_RUN_ONE] = "SELECT " RUN_COLS " FROM runs WHERE id = ?",
	[Q_RUN_CFG] = "SELECT config FROM runs WHERE id = ?",
	[Q_CHAN_SEL] = "SELECT position, name, file_index, kind = 'force', sensitivity,"
		       " noise_floor FROM channels WHERE run_id = ? ORDER BY position",
	[Q_HIT_SEL] = "SELECT idx, sample_index, time_s, status = 'accepted', reason,"
		      " double_hit_ratio, overrode, second_hit_ms, double_hit_score,"
		      " (SELECT group_concat(printf('%.17g', peak), ' ') FROM (SELECT peak FROM hit_channels c"
		      "  WHERE c.run_id = h.run_id AND c.hit_idx = h.idx ORDER BY position))"
		      " FROM hits h WHERE run_id = ? ORDER BY idx",
	[Q_PEAK_SEL] = "SELECT p.channel, p.kind = 'antiresonance', p.frequency_hz, p.level_db,"
		       " p.damping_ratio, p.coherence, p.prominence_db FROM peaks p JOIN channels c"
		       " ON c.run_id = p.run_id AND c.name = p.channel"
		       " WHERE p.run_id = ? ORDER BY c.position, p.frequency_hz",
	[Q_PEAK_SEL_CH] = "SELECT channel, kind = 'antiresonance', frequency_hz, level_db,"
			  " damping_ratio, coherence, prominence_db FROM peaks"
			  " WHERE run_id = ? AND channel = ? ORDER BY frequency_hz",
	[Q_LINE_SEL] = "SELECT b.frequency_hz, b.magnitude, b.phase_deg, b.coherence"
		       " FROM spectra s JOIN spectrum_bins b ON b.spectrum_id = s.id"
		       " WHERE s.run_id = ? AND s.channel = ? AND s.quantity = ?"
		       " AND b.frequency_hz BETWEEN ? AND ? ORDER BY b.frequency_hz",
	[Q_LINE_HAS] = "SELECT 1 FROM spectra WHERE run_id = ? AND channel = ? AND quantity = ?",
	[Q_REC_SEL] = "SELECT start_frame, data FROM hit_records WHERE run_id = ? AND hit_idx = ?",
	[Q_SPEC_SEL] = "SELECT s.channel, s.quantity, s.unit, s.df_hz FROM spectra s JOIN channels c"
		       " ON c.run_id = s.run_id AND c.name = s.channel WHERE s.run_id = ?"
		       " ORDER BY c.position, s.quantity",
	[Q_PRED_SEL] = "SELECT direction = 'axial', n, model = 'ring_hub', branch = 'torsion',"
		       " frequency_hz FROM predictions WHERE run_id = ?"
		       " ORDER BY direction DESC, frequency_hz",
};

int store_int_fail(struct store *st, int rc, const char *what)
{
	log_err("%s: %s: %s", st->path, what, sqlite3_errmsg(st->db));
	switch (rc & 0xff) {
	case SQLITE_BUSY:
	case SQLITE_LOCKED:
		return -EBUSY;
	case SQLITE_NOMEM:
		return -ENOMEM;
	case SQLITE_READONLY:
	case SQLITE_PERM:
	case SQLITE_AUTH:
		return -EACCES;
	case SQLITE_CANTOPEN:
		return -ENOENT;
	case SQLITE_NOTADB:
	case SQLITE_CORRUPT:
		return -EPROTO;
	case SQLITE_FULL:
		return -ENOSPC;
	default:
		return -EIO;
	}
}

static int exec(struct store *st, const char *s)
{
	int rc = sqlite3_exec(st->db, s, NULL, NULL, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, s);
}

static int pragma_int(struct store *st, const char *pragma, int *out)
{
	sqlite3_stmt *q;
	int rc = sqlite3_prepare_v2(st->db, pragma, -1, &q, NULL);

	if (rc != SQLITE_OK)
		return store_int_fail(st, rc, "cannot read the database header");
	rc = sqlite3_step(q);
	if (rc != SQLITE_ROW) {
		rc = store_int_fail(st, rc, "cannot read the database header");
		sqlite3_finalize(q);
		return rc;
	}
	*out = sqlite3_column_int(q, 0);
	sqlite3_finalize(q);
	return 0;
}

/*
 * WAL journal, waiting for another connection as a busy timeout would:
 * the pragma itself fails at once ("database is locked") when another
 * connection holds the file. 0 or store_int_fail's.
 */
static int set_wal(struct store *st)
{
	for (int tries = 0;; tries++) {
		int rc = sqlite3_exec(st->db, "PRAGMA journal_mode = WAL", NULL, NULL, NULL);

		if (rc == SQLITE_OK)
			return 0;
		if (((rc & 0xff) != SQLITE_BUSY && (rc & 0xff) != SQLITE_LOCKED) || tries >= 500)
			return store_int_fail(st, rc, "PRAGMA journal_mode = WAL");
		usleep(10000);	/* 5 s at most, as the busy timeout */
	}
}

/* Create the schema in an empty database, or check an existing one. */
static int migrate(struct store *st)
{
	int version, app, tables, rc;
	char buf[128];

	if ((rc = pragma_int(st, "PRAGMA user_version", &version)) < 0 ||
	    (rc = pragma_int(st, "PRAGMA application_id", &app)) < 0 ||
	    (rc = pragma_int(st, "SELECT count(*) FROM sqlite_schema", &tables)) < 0)
		return rc;
	if (tables > 0 && app != STORE_APP_ID) {
		log_err("%s: not an impactd database (it holds other tables)", st->path);
		return -EPROTO;
	}
	if (version > STORE_SCHEMA_VERSION) {
		log_err("%s: schema version %d is newer than this program's (%d)", st->path, version,
			STORE_SCHEMA_VERSION);
		return -EPROTO;
	}
	if (version == STORE_SCHEMA_VERSION)
		return 0;
	if (version == 0 && st->via_link) {	/* a planted link must not make a file a database */
		log_err("%s: a symbolic link to a file that is no impactd database: it is not made one "
			"(name the real path to create a database there)", st->path);
		return -EPROTO;
	}
	if (st->mode == STORE_RO) {
		if (version == 0)
			log_err("%s: not an impactd database (no schema)", st->path);
		else
			log_err("%s: schema version %d is older than this program's (%d): "
				"store a run with impactd to upgrade it", st->path, version,
				STORE_SCHEMA_VERSION);
		return -EPROTO;
	}
	/*
	 * A new file gets 64 KiB pages: a run is mostly spectrum lines and hit
	 * records written in bulk, and large pages write them in far fewer
	 * calls. Its page cache is sized again for those pages: SQLite had
	 * turned the 2 MiB of cache_size into pages of the 4 KiB it read the
	 * schema with, and a new store then cached up to 32 MiB of 64 KiB pages
	 * (512 KiB: a writer's, as below).
	 */
	if (version == 0 && tables == 0 &&
	    (rc = exec(st, "PRAGMA page_size = 65536; PRAGMA cache_size = " WRITER_CACHE)) < 0)
		return rc;
	/*
	 * A new file is in WAL mode from its first write, so a reader never
	 * meets the rollback journal's lock while the schema and the first
	 * run go in (the page size is set before: WAL fixes it).
	 */
	if (version == 0 && tables == 0 && !st->scratch && (rc = set_wal(st)) < 0)
		return rc;
	/* one transaction: the database is at the new version or untouched */
	if ((rc = exec(st, "BEGIN IMMEDIATE")) < 0)
		return rc;
	for (int v = version; v < STORE_SCHEMA_VERSION; v++)
		if ((rc = exec(st, schema_migration(v))) < 0)
			goto fail;
	snprintf(buf, sizeof(buf), "PRAGMA application_id = %d; PRAGMA user_version = %d;",
		 STORE_APP_ID, STORE_SCHEMA_VERSION);
	if ((rc = exec(st, buf)) < 0)
		goto fail;
	return exec(st, "COMMIT");
fail:
	sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
	return rc;
}

/* Does path + suffix exist? */
static bool side_exists(const char *path, const char *suffix)
{
	char p[1100];

	snprintf(p, sizeof(p), "%s%s", path, suffix);
	return access(p, F_OK) == 0;
}

static void side_remove(const char *path, const char *suffix)
{
	char p[1100];

	snprintf(p, sizeof(p), "%s%s", path, suffix);
	unlink(p);
}

int store_open(struct store **out, const char *path, enum store_mode mode)
{
	struct store *st;
	int flags, rc;

	if (mode == STORE_RO && access(path, F_OK) != 0) {
		log_err("%s: no such database", path);
		return -ENOENT;
	}
	st = calloc(1, sizeof(*st));
	if (st == NULL)
		return -ENOMEM;
	st->scratch = mode == STORE_SCRATCH;
	if (st->scratch)
		mode = STORE_RW;
	snprintf(st->path, sizeof(st->path), "%s", path);
	st->mode = mode;
	st->created = mode == STORE_RW && access(path, F_OK) != 0;
	{
		struct stat sb;

		st->via_link = lstat(path, &sb) == 0 && S_ISLNK(sb.st_mode);
		if (st->via_link && mode == STORE_RW && (stat(path, &sb) != 0 || sb.st_size == 0)) {
			/* a planted link must not make a file (or a new one) a database */
			log_err("%s: a symbolic link to %s: no database is made through it (name the "
				"real path to create one there)", path, sb.st_size == 0 ? "an empty file"
				: "nothing");
			free(st);
			return -EPROTO;
		}
	}
	st->had_wal = side_exists(path, "-wal");
	st->had_shm = side_exists(path, "-shm");
	flags = mode == STORE_RO ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
	rc = sqlite3_open_v2(path, &st->db, flags, NULL);
	if (rc != SQLITE_OK) {
		rc = st->db ? store_int_fail(st, rc, "cannot open database") : -ENOMEM;
		goto fail;
	}
	sqlite3_busy_timeout(st->db, 5000);
	sqlite3_extended_result_codes(st->db, 1);
	if (st->scratch && (rc = exec(st, "PRAGMA journal_mode = OFF; PRAGMA synchronous = OFF;"
				      " PRAGMA locking_mode = EXCLUSIVE")) < 0)
		goto fail;
	if ((rc = store_int_add_functions(st)) < 0 || (rc = migrate(st)) < 0)
		goto fail;
	/*
	 * WAL with synchronous = NORMAL: a crash of the process (SIGKILL
	 * included) loses nothing committed and never shows half a run; only a
	 * power cut right after a commit can roll that last run back, whole.
	 */
	if (mode == STORE_RW && !st->scratch &&
	    ((rc = set_wal(st)) < 0 || (rc = exec(st, "PRAGMA synchronous = NORMAL")) < 0))
		goto fail;
	/*
	 * The -wal and -shm stay when the last writer closes (the -wal
	 * emptied: the database file holds everything). A reader who may read
	 * them but not write the directory (group impactd of an installed
	 * service) can then open the store read-only at any time, not only
	 * while the daemon holds it; SQLite makes them with the database's mode.
	 */
	if (mode == STORE_RW) {
		int persist = 1;

		sqlite3_file_control(st->db, "main", SQLITE_FCNTL_PERSIST_WAL, &persist);
	}
	/*
	 * A writer appends a run in bulk and reads little back: 512 KiB of
	 * page cache (8 of its 64 KiB pages) serve it as 2 MiB do, and the
	 * daemon's peak memory, where the run's end meets the modal fit, is
	 * 1.5 MiB lower (README Performance). Readers keep SQLite's 2 MiB.
	 */
	if (mode == STORE_RW && (rc = exec(st, "PRAGMA cache_size = " WRITER_CACHE)) < 0)
		goto fail;
	if ((rc = exec(st, st->scratch ? "PRAGMA foreign_keys = OFF" : "PRAGMA foreign_keys = ON")) < 0)
		goto fail;
	for (int i = 0; i < Q_COUNT; i++) {
		if (mode == STORE_RO && i <= Q_REC_INS)
			continue;
		rc = sqlite3_prepare_v3(st->db, sql[i], -1, SQLITE_PREPARE_PERSISTENT, &st->q[i], NULL);
		if (rc != SQLITE_OK) {
			rc = store_int_fail(st, rc, "cannot prepare statement");
			goto fail;
		}
	}
	*out = st;
	return 0;
fail:
	st->refused = true;
	store_close(st);
	return rc;
}


int store_probe(const char *path)
{
	struct store *st;
	int rc;

	if ((rc = store_open(&st, path, STORE_RW)) < 0)
		return rc;
	sqlite3_busy_timeout(st->db, 500);	/* a session waits for no one */
	if (sqlite3_db_readonly(st->db, "main") == 1) {
		log_err("%s: the database is read-only", path);
		rc = -EACCES;
	} else if ((rc = exec(st, "BEGIN IMMEDIATE")) == 0) {
		rc = exec(st, "ROLLBACK");
	}
	store_close(st);
	return rc;
}

void store_close(struct store *st)
{
	if (st == NULL)
		return;
	if (st->in_run)
		store_abort_run(st);
	for (int i = 0; i < Q_COUNT; i++)
		sqlite3_finalize(st->q[i]);
	for (int i = 0; i < STORE_MAX_TABLES; i++)
		sqlite3_finalize(st->put[i]);
	/* what the -wal holds into the database, and the -wal emptied: it stays (PERSIST_WAL) */
	if (st->mode == STORE_RW && !st->refused && !st->scratch)
		sqlite3_exec(st->db, "PRAGMA wal_checkpoint(TRUNCATE)", NULL, NULL, NULL);
	sqlite3_close(st->db);
	/*
	 * Leave nothing that was not there: a file this open created for a run
	 * that never landed (a schema and no run), and the -wal and -shm a
	 * reader made beside a database it refused.
	 */
	if (st->created && !st->committed) {
		unlink(st->path);
		side_remove(st->path, "-wal");
		side_remove(st->path, "-shm");
	} else if (st->refused) {
		if (!st->had_wal)
			side_remove(st->path, "-wal");
		if (!st->had_shm)
			side_remove(st->path, "-shm");
	}
	free(st);
}

int store_int_step_done(struct store *st, sqlite3_stmt *q, const char *what)
{
	int rc = sqlite3_step(q);

	sqlite3_reset(q);
	sqlite3_clear_bindings(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, what);
}

void store_int_bind_real(sqlite3_stmt *q, int i, double v)
{
	if (isnan(v))
		sqlite3_bind_null(q, i);
	else
		sqlite3_bind_double(q, i, v);
}

/* A random (version 4) UUID into out [37]. 0, or -errno when the kernel gives no randomness. */
static int make_uuid(char *out)
{
	unsigned char b[16];

	if (getrandom(b, sizeof(b), 0) != (ssize_t)sizeof(b))
		return -errno;
	b[6] = (unsigned char)((b[6] & 0x0f) | 0x40);	/* version 4 */
	b[8] = (unsigned char)((b[8] & 0x3f) | 0x80);	/* the RFC 4122 variant */
	snprintf(out, 37, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", b[0], b[1],
		 b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15]);
	return 0;
}

int store_begin_run(struct store *st, struct store_run *r)
{
	sqlite3_stmt *q = st->q[Q_RUN_INS];
	int rc;

	if (st->mode != STORE_RW || st->in_run)
		return -EINVAL;
	if (r->uuid[0] == '\0' && (rc = make_uuid(r->uuid)) < 0) {
		log_err("%s: no random bytes for the run's UUID: %s", st->path, strerror(-rc));
		return rc;
	}
	{
		time_t now = time(NULL);
		struct tm tm;

		gmtime_r(&now, &tm);
		strftime(r->stored_at, sizeof(r->stored_at), "%Y-%m-%dT%H:%M:%SZ", &tm);
		if (r->started_at[0] == '\0')
			snprintf(r->started_at, sizeof(r->started_at), "%s", r->stored_at);
	}
	if ((rc = exec(st, "BEGIN IMMEDIATE")) < 0)
		return rc;
	st->in_run = true;
	if (r->parent_id > 0)
		sqlite3_bind_int64(q, 1, r->parent_id);
	sqlite3_bind_text(q, 2, r->wheel, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 3, r->started_at, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 4, r->source, -1, SQLITE_STATIC);
	if (r->source_sha256[0])
		sqlite3_bind_text(q, 5, r->source_sha256, -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 6, r->sample_rate);
	sqlite3_bind_int64(q, 7, r->block);
	sqlite3_bind_int64(q, 8, r->frames);
	sqlite3_bind_text(q, 9, r->window, -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 10, r->exp_decay);
	sqlite3_bind_double(q, 11, r->force_window);
	sqlite3_bind_int64(q, 12, r->averages_target);
	sqlite3_bind_text(q, 13, r->config ? r->config : "", -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 14, r->program_version, -1, SQLITE_STATIC);
	if (r->operator_[0])
		sqlite3_bind_text(q, 15, r->operator_, -1, SQLITE_STATIC);
	if (r->notes[0])
		sqlite3_bind_text(q, 16, r->notes, -1, SQLITE_STATIC);
	if (r->recording[0])
		sqlite3_bind_text(q, 17, r->recording, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 18, r->stored_at, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 19, r->uuid, -1, SQLITE_STATIC);
	if (r->stand[0])
		sqlite3_bind_text(q, 20, r->stand, -1, SQLITE_STATIC);
	if ((rc = store_int_step_done(st, q, "cannot store the run")) < 0) {
		store_abort_run(st);
		return rc;
	}
	r->id = sqlite3_last_insert_rowid(st->db);
	return 0;
}

int store_add_channel(struct store *st, int64_t run, const struct store_channel *c)
{
	sqlite3_stmt *q = st->q[Q_CHAN_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, c->position);
	sqlite3_bind_text(q, 3, c->name, -1, SQLITE_STATIC);
	sqlite3_bind_int(q, 4, c->file_index);
	sqlite3_bind_text(q, 5, c->force ? "force" : "acceleration", -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 6, c->force ? "N" : "m/s^2", -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 7, c->sensitivity);
	sqlite3_bind_text(q, 8, c->force ? "mV/N" : "mV/g", -1, SQLITE_STATIC);
	store_int_bind_real(q, 9, c->noise_floor);
	return store_int_step_done(st, q, "cannot store a channel");
}

int store_add_hit(struct store *st, int64_t run, const struct store_hit *h)
{
	sqlite3_stmt *q = st->q[Q_HIT_INS];
	int rc;

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, h->index);
	sqlite3_bind_int64(q, 3, h->sample_index);
	sqlite3_bind_double(q, 4, h->time_s);
	sqlite3_bind_text(q, 5, h->accepted ? "accepted" : "rejected", -1, SQLITE_STATIC);
	if (h->reason)
		sqlite3_bind_text(q, 6, h->reason, -1, SQLITE_STATIC);
	store_int_bind_real(q, 7, h->double_hit_ratio);
	if (h->overrode)
		sqlite3_bind_text(q, 8, h->overrode, -1, SQLITE_STATIC);
	store_int_bind_real(q, 9, h->second_hit_ms);
	store_int_bind_real(q, 10, h->double_hit_score);
	if ((rc = store_int_step_done(st, q, "cannot store a hit")) < 0 || h->peak == NULL)
		return rc;
	q = st->q[Q_HITCH_INS];
	for (size_t c = 0; c < h->nch; c++) {
		sqlite3_bind_int64(q, 1, run);
		sqlite3_bind_int(q, 2, h->index);
		sqlite3_bind_int(q, 3, (int)c);
		sqlite3_bind_double(q, 4, h->peak[c]);
		if ((rc = store_int_step_done(st, q, "cannot store a hit")) < 0)
			return rc;
	}
	return 0;
}

int store_add_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity,
		       const char *unit, size_t nb, double df, const double *mag,
		       const double *phase_deg, const double *coherence)
{
	sqlite3_stmt *q = st->q[Q_SPEC_INS];
	sqlite3_int64 id;
	int rc;

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, channel, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 3, quantity, -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 4, df);
	sqlite3_bind_text(q, 5, unit, -1, SQLITE_STATIC);
	if ((rc = store_int_step_done(st, q, "cannot store a spectrum")) < 0)
		return rc;
	id = sqlite3_last_insert_rowid(st->db);
	q = st->q[Q_LINE_INS];
	for (size_t k = 0; k < nb; k++) {
		if (!isfinite(mag[k]))
			continue;	/* undefined there (a receptance at 0 Hz): no line */
		sqlite3_bind_int64(q, 1, id);
		sqlite3_bind_int64(q, 2, (sqlite3_int64)k);
		sqlite3_bind_double(q, 3, (double)k * df);
		sqlite3_bind_double(q, 4, mag[k]);
		if (phase_deg)
			store_int_bind_real(q, 5, phase_deg[k]);
		if (coherence)
			store_int_bind_real(q, 6, coherence[k]);
		rc = sqlite3_step(q);
		sqlite3_reset(q);	/* every column is bound again on the next line */
		if (rc != SQLITE_DONE)
			return store_int_fail(st, rc, "cannot store a spectrum");
	}
	sqlite3_clear_bindings(q);
	return 0;
}

int store_add_peak(struct store *st, int64_t run, const struct store_peak *p)
{
	sqlite3_stmt *q = st->q[Q_PEAK_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, p->channel, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 3, p->antiresonance ? "antiresonance" : "peak", -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 4, p->frequency_hz);
	sqlite3_bind_double(q, 5, p->level_db);
	store_int_bind_real(q, 6, p->damping_ratio);
	store_int_bind_real(q, 7, p->coherence);
	sqlite3_bind_double(q, 8, p->prominence_db);
	return store_int_step_done(st, q, "cannot store a peak");
}

int store_add_prediction(struct store *st, int64_t run, const struct store_prediction *p)
{
	sqlite3_stmt *q = st->q[Q_PRED_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, p->axial ? "axial" : "radial", -1, SQLITE_STATIC);
	sqlite3_bind_int(q, 3, p->n);
	sqlite3_bind_text(q, 4, p->hub ? "ring_hub" : "ring", -1, SQLITE_STATIC);
	if (p->axial)
		sqlite3_bind_text(q, 5, p->torsion ? "torsion" : "bending", -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 6, p->frequency_hz);
	return store_int_step_done(st, q, "cannot store a prediction");
}

int store_add_gap(struct store *st, int64_t run, int idx, int64_t sample_index, const char *kind)
{
	sqlite3_stmt *q = st->q[Q_GAP_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, idx);
	sqlite3_bind_int64(q, 3, sample_index);
	sqlite3_bind_text(q, 4, kind, -1, SQLITE_STATIC);
	return store_int_step_done(st, q, "cannot store a gap");
}

int store_commit_run(struct store *st, int64_t run, int64_t accepted, int64_t rejected)
{
	sqlite3_stmt *q = st->q[Q_RUN_FIN];
	int rc;

	if (!st->in_run)
		return -EINVAL;
	sqlite3_bind_int64(q, 1, accepted);
	sqlite3_bind_int64(q, 2, rejected);
	sqlite3_bind_int64(q, 3, run);
	if ((rc = store_int_step_done(st, q, "cannot store the run")) < 0 || (rc = exec(st, "COMMIT")) < 0) {
		store_abort_run(st);
		return rc;
	}
	st->in_run = false;
	st->committed = true;
	return 0;
}

void store_abort_run(struct store *st)
{
	if (st->in_run)
		sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
	st->in_run = false;
}

