/*
 * store_import.c - runs copied from another database of this schema: the
 * spill file a daemon writes when its store will not take a session
 * (persist.h). See store_import in store.h.
 *
 * The other file is attached; each of its runs is copied in one
 * transaction with a new id: the runs row, every table keyed on run_id
 * (found from the schema, in creation order, so that a row's parent is
 * copied before it), and the spectra with their bins under new spectrum
 * ids. The columns are read from the schema too, so a table a later
 * version adds is copied without a change here. A run already in the
 * store (the same wheel, start time, source, frames and configuration) is
 * skipped: importing twice copies nothing the second time.
 */
#include "store_int.h"
#include "log.h"
#include "vec.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define IMPORT_SQL_MAX 4096

/* Prepare s, or log what failed. */
static int prep(struct store *st, const char *s, sqlite3_stmt **q)
{
	int rc = sqlite3_prepare_v2(st->db, s, -1, q, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, "prepare the import");
}

static int run_sql(struct store *st, const char *s, const char *what)
{
	int rc = sqlite3_exec(st->db, s, NULL, NULL, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, what);
}

/*
 * table's columns in main, comma-separated into cols [size: len]; in sel the
 * same list with the column `key` replaced by ?1 and the column `skip`
 * left out of both (NULL: none). 0 or a negative errno.
 */
static int columns(struct store *st, const char *table, const char *key, const char *skip,
		   char *cols, char *sel, size_t len)
{
	sqlite3_stmt *q;
	size_t nc = 0, ns = 0;
	int rc;

	if ((rc = prep(st, "SELECT name FROM pragma_table_info(?1, 'main') ORDER BY cid", &q)) < 0)
		return rc;
	sqlite3_bind_text(q, 1, table, -1, SQLITE_STATIC);
	cols[0] = sel[0] = '\0';
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		const char *name = (const char *)sqlite3_column_text(q, 0);
		const char *sep = nc ? ", " : "";

		if (skip && strcmp(name, skip) == 0)
			continue;
		nc += (size_t)snprintf(cols + nc, len - nc, "%s\"%s\"", sep, name);
		if (key && strcmp(name, key) == 0)
			ns += (size_t)snprintf(sel + ns, len - ns, "%s?1", sep);
		else
			ns += (size_t)snprintf(sel + ns, len - ns, "%s\"%s\"", sep, name);
		if (nc >= len || ns >= len) {
			sqlite3_finalize(q);
			return -ENAMETOOLONG;
		}
	}
	sqlite3_finalize(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, "read the schema");
}

/*
 * INSERT INTO main.table (cols) SELECT sel FROM other.table WHERE where_col = ?2,
 * with ?1 = to and ?2 = from. Returns 0 or a negative errno.
 */
static int copy_rows(struct store *st, const char *table, const char *key, const char *skip,
		     const char *where_col, int64_t to, int64_t from)
{
	char cols[IMPORT_SQL_MAX / 2], sel[IMPORT_SQL_MAX / 2], sql[IMPORT_SQL_MAX + 256];
	sqlite3_stmt *q;
	int rc;

	if ((rc = columns(st, table, key, skip, cols, sel, sizeof(cols))) < 0)
		return rc;
	snprintf(sql, sizeof(sql), "INSERT INTO main.\"%s\" (%s) SELECT %s FROM other.\"%s\" WHERE \"%s\" = ?2",
		 table, cols, sel, table, where_col);
	if ((rc = prep(st, sql, &q)) < 0)
		return rc;
	sqlite3_bind_int64(q, 1, to);
	sqlite3_bind_int64(q, 2, from);
	rc = sqlite3_step(q);
	sqlite3_finalize(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, table);
}

/* The spectra of run from, with their bins, under run to. */
static int copy_spectra(struct store *st, int64_t to, int64_t from)
{
	sqlite3_stmt *q;
	int rc;

	if ((rc = prep(st, "SELECT id FROM other.spectra WHERE run_id = ?1 ORDER BY id", &q)) < 0)
		return rc;
	sqlite3_bind_int64(q, 1, from);
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		int64_t sid = sqlite3_column_int64(q, 0);
		int r2;

		if ((r2 = copy_rows(st, "spectra", "run_id", "id", "id", to, sid)) < 0 ||
		    (r2 = copy_rows(st, "spectrum_bins", "spectrum_id", NULL, "spectrum_id",
				    sqlite3_last_insert_rowid(st->db), sid)) < 0) {
			sqlite3_finalize(q);
			return r2;
		}
	}
	sqlite3_finalize(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, "spectra");
}

/* Every table keyed on run_id but spectra, in the order the schema made them. */
static const char keyed_tables[] =
	"SELECT t.name FROM main.sqlite_schema t WHERE t.type = 'table' AND t.name <> 'spectra'"
	" AND EXISTS (SELECT 1 FROM pragma_table_info(t.name, 'main') c WHERE c.name = 'run_id')"
	" ORDER BY t.rowid";

/* Copy run from as a new run; *to: its id. 0 or a negative errno. */
static int copy_run(struct store *st, int64_t from, int64_t *to)
{
	sqlite3_stmt *q;
	int rc;

	if ((rc = copy_rows(st, "runs", NULL, "id", "id", 0, from)) < 0)
		return rc;
	*to = sqlite3_last_insert_rowid(st->db);
	if ((rc = prep(st, "UPDATE main.runs SET parent_run_id = NULL WHERE id = ?1", &q)) < 0)
		return rc;
	sqlite3_bind_int64(q, 1, *to);	/* its parent is in the other file */
	rc = sqlite3_step(q);
	sqlite3_finalize(q);
	if (rc != SQLITE_DONE)
		return store_int_fail(st, rc, "runs");
	if ((rc = prep(st, keyed_tables, &q)) < 0)
		return rc;
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		int r2 = copy_rows(st, (const char *)sqlite3_column_text(q, 0), "run_id", NULL,
				   "run_id", *to, from);

		if (r2 < 0) {
			sqlite3_finalize(q);
			return r2;
		}
	}
	sqlite3_finalize(q);
	if (rc != SQLITE_DONE)
		return store_int_fail(st, rc, "read the schema");
	return copy_spectra(st, *to, from);
}

/* The run of the store the other file's run from already is, or 0. */
static int64_t already(struct store *st, int64_t from)
{
	sqlite3_stmt *q;
	int64_t id = 0;

	if (prep(st, "SELECT m.id FROM main.runs m JOIN other.runs o ON o.id = ?1"
		 " AND m.wheel = o.wheel AND m.started_at = o.started_at AND m.source = o.source"
		 " AND m.frames = o.frames AND m.config = o.config", &q) < 0)
		return -1;
	sqlite3_bind_int64(q, 1, from);
	if (sqlite3_step(q) == SQLITE_ROW)
		id = sqlite3_column_int64(q, 0);
	sqlite3_finalize(q);
	return id;
}

/* The other file's runs, oldest first, into *ids [*n]. 0 or a negative errno. */
static int other_runs(struct store *st, int64_t **ids, size_t *n)
{
	sqlite3_stmt *q;
	size_t cap = 0;
	int rc;

	*ids = NULL;
	*n = 0;
	if ((rc = prep(st, "SELECT id FROM other.runs ORDER BY id", &q)) < 0)
		return rc;
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		if (vec_grow(ids, &cap, *n, sizeof(**ids), 16) < 0) {
			sqlite3_finalize(q);
			return -ENOMEM;
		}
		(*ids)[(*n)++] = sqlite3_column_int64(q, 0);
	}
	sqlite3_finalize(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, "read the runs");
}

/* Attach path as "other", if it is a database of this store's schema version. */
static int attach(struct store *st, const char *path)
{
	struct store *probe = NULL;
	sqlite3_stmt *q;
	int rc;

	if ((rc = store_open(&probe, path, STORE_RO)) < 0)	/* says what is wrong with it */
		return rc;
	store_close(probe);
	if ((rc = prep(st, "ATTACH DATABASE ?1 AS other", &q)) < 0)
		return rc;
	sqlite3_bind_text(q, 1, path, -1, SQLITE_STATIC);
	rc = sqlite3_step(q);
	sqlite3_finalize(q);
	if (rc != SQLITE_DONE)
		return store_int_fail(st, rc, "attach the file to import");
	if ((rc = prep(st, "SELECT (SELECT user_version FROM other.pragma_user_version)"
		       " = (SELECT user_version FROM main.pragma_user_version)", &q)) < 0)
		return rc;
	rc = sqlite3_step(q) == SQLITE_ROW && sqlite3_column_int(q, 0) == 1 ? 0 : -EPROTO;
	sqlite3_finalize(q);
	if (rc < 0)
		log_err("%s: another schema version than %s's: open it with this impactctl once "
			"(impactctl --db FILE runs), then import it", path, st->path);
	return rc;
}

int store_import(struct store *st, const char *path, struct store_import_result *res)
{
	int64_t *ids = NULL;
	size_t n = 0;
	int rc;

	memset(res, 0, sizeof(*res));
	if (st->mode != STORE_RW || st->in_run)
		return -EINVAL;
	if ((rc = attach(st, path)) < 0) {
		sqlite3_exec(st->db, "DETACH DATABASE other", NULL, NULL, NULL);
		return rc;
	}
	rc = other_runs(st, &ids, &n);
	if (rc == 0 && n > 0)
		rc = run_sql(st, "BEGIN IMMEDIATE", "begin the import");
	for (size_t i = 0; rc == 0 && i < n; i++) {
		int64_t have = already(st, ids[i]), to = 0;

		if (have < 0) {
			rc = -EIO;
		} else if (have > 0) {
			log_info("%s: run %lld is already in %s as run %lld: skipped", path,
				 (long long)ids[i], st->path, (long long)have);
			res->skipped++;
		} else if ((rc = copy_run(st, ids[i], &to)) == 0) {
			log_info("%s: run %lld imported as run %lld", path, (long long)ids[i], (long long)to);
			if (res->imported++ == 0)
				res->first_id = to;
			res->last_id = to;
		}
	}
	if (rc == 0 && n > 0)
		rc = run_sql(st, "COMMIT", "commit the import");
	if (rc < 0 && !sqlite3_get_autocommit(st->db))
		sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
	sqlite3_exec(st->db, "DETACH DATABASE other", NULL, NULL, NULL);
	free(ids);
	if (rc < 0) {
		memset(res, 0, sizeof(*res));
		log_err("%s: nothing imported into %s", path, st->path);
		return rc;
	}
	if (res->imported)
		st->committed = true;
	return res->imported;
}
