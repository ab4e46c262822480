/*
 * store_edit.c - changes to stored runs: delete, annotate, and their
 * history (see store.h). Each change is one transaction; an annotation
 * keeps the value it replaced in run_edits.
 */
#include "store_int.h"
#include "log.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

/* sql prepared on st, or store_int_fail's. */
static int prep(struct store *st, const char *sql, sqlite3_stmt **q)
{
	int rc = sqlite3_prepare_v2(st->db, sql, -1, q, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, "prepare a change");
}

/* One statement without rows or arguments. */
static int run_sql(struct store *st, const char *sql)
{
	int rc = sqlite3_exec(st->db, sql, NULL, NULL, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, sql);
}

/* End the transaction: COMMIT when rc is 0, else ROLLBACK. rc, or COMMIT's failure. */
static int finish(struct store *st, int rc)
{
	if (rc == 0 && (rc = run_sql(st, "COMMIT")) == 0)
		st->committed = true;
	else
		run_sql(st, "ROLLBACK");
	return rc;
}

int store_delete_run(struct store *st, int64_t id, int64_t *children, size_t *nchildren)
{
	sqlite3_stmt *q;
	int rc;

	*nchildren = 0;
	if (st->mode != STORE_RW || st->in_run)
		return -EINVAL;
	if ((rc = run_sql(st, "BEGIN IMMEDIATE")) < 0)
		return rc;
	if ((rc = store_get_run(st, id, &(struct store_run){ 0 })) < 0) {	/* logged */
		run_sql(st, "ROLLBACK");
		return rc;
	}
	if ((rc = prep(st, "SELECT id FROM runs WHERE parent_run_id = ? ORDER BY id", &q)) < 0) {
		run_sql(st, "ROLLBACK");
		return rc;
	}
	sqlite3_bind_int64(q, 1, id);
	while (sqlite3_step(q) == SQLITE_ROW)
		if ((*nchildren)++ < STORE_MAX_CHILDREN)
			children[*nchildren - 1] = sqlite3_column_int64(q, 0);
	sqlite3_finalize(q);
	if (*nchildren) {
		run_sql(st, "ROLLBACK");
		return -EEXIST;
	}
	if ((rc = prep(st, "DELETE FROM runs WHERE id = ?", &q)) == 0) {
		sqlite3_bind_int64(q, 1, id);
		rc = store_int_step_done(st, q, "delete the run");
		sqlite3_finalize(q);
	}
	return finish(st, rc);
}

int store_annotate_run(struct store *st, int64_t id, const char *field, const char *value)
{
	char sql[200], at[32];
	time_t now = time(NULL);
	struct tm tm;
	sqlite3_stmt *q;
	int rc;

	if (strcmp(field, "wheel") != 0 && strcmp(field, "notes") != 0)
		return -EINVAL;
	if (st->mode != STORE_RW || st->in_run)
		return -EINVAL;
	gmtime_r(&now, &tm);
	strftime(at, sizeof(at), "%Y-%m-%dT%H:%M:%SZ", &tm);
	if ((rc = run_sql(st, "BEGIN IMMEDIATE")) < 0)
		return rc;
	if ((rc = store_get_run(st, id, &(struct store_run){ 0 })) < 0) {	/* logged */
		run_sql(st, "ROLLBACK");
		return rc;
	}
	/* field is one of two names, checked above: the old value first, then the new */
	snprintf(sql, sizeof(sql), "INSERT INTO run_edits SELECT id, ?2, '%s', %s, ?3 FROM runs"
		 " WHERE id = ?1", field, field);
	if ((rc = prep(st, sql, &q)) == 0) {
		sqlite3_bind_int64(q, 1, id);
		sqlite3_bind_text(q, 2, at, -1, SQLITE_STATIC);
		if (value[0] || strcmp(field, "wheel") == 0)
			sqlite3_bind_text(q, 3, value, -1, SQLITE_STATIC);
		rc = store_int_step_done(st, q, "keep the run's history");
		sqlite3_finalize(q);
	}
	snprintf(sql, sizeof(sql), "UPDATE runs SET %s = ?2 WHERE id = ?1", field);
	if (rc == 0 && (rc = prep(st, sql, &q)) == 0) {
		sqlite3_bind_int64(q, 1, id);
		if (value[0] || strcmp(field, "wheel") == 0)
			sqlite3_bind_text(q, 2, value, -1, SQLITE_STATIC);
		rc = store_int_step_done(st, q, "change the run");
		sqlite3_finalize(q);
	}
	return finish(st, rc);
}

int store_foreach_edit(struct store *st, int64_t run, store_edit_cb cb, void *ctx)
{
	sqlite3_stmt *q;
	int rc;

	if ((rc = prep(st, "SELECT at, field, ifnull(old_value, ''), ifnull(new_value, '')"
		       " FROM run_edits WHERE run_id = ? ORDER BY at, rowid", &q)) < 0)
		return rc;
	sqlite3_bind_int64(q, 1, run);
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		struct store_edit e;
		int r;

		store_int_text_col(q, 0, e.at, sizeof(e.at));
		store_int_text_col(q, 1, e.field, sizeof(e.field));
		store_int_text_col(q, 2, e.old_value, sizeof(e.old_value));
		store_int_text_col(q, 3, e.new_value, sizeof(e.new_value));
		if ((r = cb(ctx, &e)) != 0) {
			sqlite3_finalize(q);
			return r;
		}
	}
	sqlite3_finalize(q);
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, "read the run's history");
}
