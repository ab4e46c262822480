/*
 * store_rows.c - a run's rows as they are, table by table, for a copy to
 * or from another engine (see store.h): the tables and their columns are
 * read from the schema, so a table a later version adds is copied without
 * a change here.
 */
#include "store_int.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

/* The declared type's name as a value type. */
static enum store_vtype decl_type(const char *t)
{
	return !strcasecmp(t, "INTEGER") ? STORE_V_INT : !strcasecmp(t, "REAL") ? STORE_V_REAL
	       : !strcasecmp(t, "BLOB") ? STORE_V_BLOB : STORE_V_TEXT;
}

/* t's columns from the schema; key: the column that names the run. 0 or <0. */
static int describe(struct store *st, struct store_table *t, const char *key)
{
	sqlite3_stmt *q;
	int rc;

	rc = sqlite3_prepare_v2(st->db, "SELECT name, type FROM pragma_table_info(?1, 'main') ORDER BY cid",
				-1, &q, NULL);
	if (rc != SQLITE_OK)
		return store_int_fail(st, rc, "read the schema");
	sqlite3_bind_text(q, 1, t->name, -1, SQLITE_STATIC);
	t->ncols = 0;
	t->key = -1;
	while ((rc = sqlite3_step(q)) == SQLITE_ROW && t->ncols < STORE_MAX_COLUMNS) {
		snprintf(t->col[t->ncols], sizeof(t->col[0]), "%s", (const char *)sqlite3_column_text(q, 0));
		t->decl[t->ncols] = decl_type((const char *)sqlite3_column_text(q, 1));
		if (strcmp(t->col[t->ncols], key) == 0)
			t->key = t->ncols;
		t->ncols++;
	}
	sqlite3_finalize(q);
	if (rc == SQLITE_ROW)
		return -E2BIG;
	return rc == SQLITE_DONE && t->key >= 0 ? 0 : rc == SQLITE_DONE ? -EPROTO
									 : store_int_fail(st, rc, "read the schema");
}

int store_tables(struct store *st, struct store_table *t, int max)
{
	sqlite3_stmt *q;
	int n = 0, rc;

	if (max < 2)
		return -E2BIG;
	snprintf(t[n].name, sizeof(t[n].name), "runs");
	if ((rc = describe(st, &t[n], "id")) < 0)
		return rc;
	t[n].index = n;
	n++;
	rc = sqlite3_prepare_v2(st->db, "SELECT t.name FROM main.sqlite_schema t WHERE t.type = 'table'"
				" AND EXISTS (SELECT 1 FROM pragma_table_info(t.name, 'main') c"
				" WHERE c.name = 'run_id') ORDER BY t.rowid", -1, &q, NULL);
	if (rc != SQLITE_OK)
		return store_int_fail(st, rc, "read the schema");
	while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		if (n + 1 >= max) {
			sqlite3_finalize(q);
			return -E2BIG;
		}
		snprintf(t[n].name, sizeof(t[n].name), "%s", (const char *)sqlite3_column_text(q, 0));
		t[n].index = n;
		if ((rc = describe(st, &t[n++], "run_id")) < 0) {
			sqlite3_finalize(q);
			return rc;
		}
	}
	sqlite3_finalize(q);
	if (rc != SQLITE_DONE)
		return store_int_fail(st, rc, "read the schema");
	snprintf(t[n].name, sizeof(t[n].name), "spectrum_bins");
	t[n].index = n;
	if ((rc = describe(st, &t[n], "spectrum_id")) < 0)
		return rc;
	return n + 1;
}

int store_foreach_row(struct store *st, const struct store_table *t, bool all, int64_t key,
		      store_row_cb cb, void *ctx)
{
	char sql[256];
	struct store_value v[STORE_MAX_COLUMNS];
	sqlite3_stmt *q;
	int rc, stop = 0;

	if (all)
		snprintf(sql, sizeof(sql), "SELECT * FROM main.\"%s\" ORDER BY rowid", t->name);
	else
		snprintf(sql, sizeof(sql), "SELECT * FROM main.\"%s\" WHERE \"%s\" = ?1", t->name,
			 t->col[t->key]);
	if ((rc = sqlite3_prepare_v2(st->db, sql, -1, &q, NULL)) != SQLITE_OK)
		return store_int_fail(st, rc, t->name);
	sqlite3_bind_int64(q, 1, key);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		for (int c = 0; c < t->ncols; c++) {
			int ty = sqlite3_column_type(q, c);

			memset(&v[c], 0, sizeof(v[c]));
			if (ty == SQLITE_INTEGER) {
				v[c].type = STORE_V_INT;
				v[c].i = sqlite3_column_int64(q, c);
			} else if (ty == SQLITE_FLOAT) {
				v[c].type = STORE_V_REAL;
				v[c].d = sqlite3_column_double(q, c);
			} else if (ty == SQLITE_TEXT) {
				v[c].type = STORE_V_TEXT;
				v[c].p = sqlite3_column_text(q, c);
				v[c].len = (size_t)sqlite3_column_bytes(q, c);
			} else if (ty == SQLITE_BLOB) {
				v[c].type = STORE_V_BLOB;
				v[c].p = sqlite3_column_blob(q, c);
				v[c].len = (size_t)sqlite3_column_bytes(q, c);
			}
		}
		stop = cb(ctx, v);
	}
	sqlite3_finalize(q);
	if (stop)
		return stop;
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, t->name);
}

int store_put_row(struct store *st, const struct store_table *t, const struct store_value *v)
{
	sqlite3_stmt *q;
	int rc;

	if (t->index < 0 || t->index >= STORE_MAX_TABLES || st->mode != STORE_RW)
		return -EINVAL;
	if ((q = st->put[t->index]) == NULL) {
		char sql[1024];
		size_t n = (size_t)snprintf(sql, sizeof(sql), "INSERT INTO main.\"%s\" VALUES (", t->name);

		for (int c = 0; c < t->ncols && n < sizeof(sql); c++)
			n += (size_t)snprintf(sql + n, sizeof(sql) - n, c ? ",?" : "?");
		if (n + 2 >= sizeof(sql))
			return -ENAMETOOLONG;
		strcat(sql, ")");
		if ((rc = sqlite3_prepare_v2(st->db, sql, -1, &q, NULL)) != SQLITE_OK)
			return store_int_fail(st, rc, t->name);
		st->put[t->index] = q;
	}
	for (int c = 0; c < t->ncols; c++) {
		if (v[c].type == STORE_V_INT)
			sqlite3_bind_int64(q, c + 1, v[c].i);
		else if (v[c].type == STORE_V_REAL)
			sqlite3_bind_double(q, c + 1, v[c].d);
		else if (v[c].type == STORE_V_TEXT)
			sqlite3_bind_text(q, c + 1, v[c].p, (int)v[c].len, SQLITE_TRANSIENT);
		else if (v[c].type == STORE_V_BLOB)
			sqlite3_bind_blob(q, c + 1, v[c].p, (int)v[c].len, SQLITE_TRANSIENT);
		else
			sqlite3_bind_null(q, c + 1);
	}
	return store_int_step_done(st, q, t->name);
}

int store_begin_copy(struct store *st)
{
	int rc;

	if (st->mode != STORE_RW || st->in_run)
		return -EINVAL;
	rc = sqlite3_exec(st->db, "BEGIN IMMEDIATE", NULL, NULL, NULL);
	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, "begin the copy");
}

int store_end_copy(struct store *st, bool commit)
{
	int rc;

	if (!commit) {
		sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
		return 0;
	}
	if ((rc = sqlite3_exec(st->db, "COMMIT", NULL, NULL, NULL)) != SQLITE_OK)
		return store_int_fail(st, rc, "commit the copy");
	st->committed = true;
	return 0;
}
