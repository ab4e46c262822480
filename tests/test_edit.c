/*
 * test_edit.c - impactctl delete and annotate on a real store: a deleted
 * run leaves no row in any table that names a run, and every other run's
 * rows as they were; a run with reprocessed children is not deleted, and
 * the refusal names them; without --yes nothing happens. annotate changes
 * the wheel (runs --wheel finds it under the new id) and the notes, keeps
 * each old value in run_edits, and show prints the history.
 */
#include "harness.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *dir;
static char db[600], impactctl[512];

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/edit.db", dir);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	if (h_replay("wheel_wear_0", "wheel_wear_0.flac", db, "W-17") != 0 ||	/* run 1 */
	    h_replay("wheel_wear_1", "wheel_wear_1.flac", db, "W-18") != 0)	/* run 2 */
		return -1;
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

/* impactctl --db db ARGS...: the exit status, stdout and stderr (malloc'd). */
static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl_db(db, dir, out, err, args);
}

/* Rows naming run id, over every table with a run_id (or id, for runs) column. */
static long long rows_of(long long id)
{
	sqlite3 *d;
	sqlite3_stmt *q;
	long long total = 0;

	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(d, "SELECT m.name, p.name FROM sqlite_master m, "
			 "pragma_table_info(m.name) p WHERE m.type = 'table' AND (p.name = 'run_id' OR "
			 "(m.name = 'runs' AND p.name = 'id'))", -1, &q, NULL), SQLITE_OK);
	while (sqlite3_step(q) == SQLITE_ROW) {
		char sql[200];

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM \"%s\" WHERE %s = %lld",
			 (const char *)sqlite3_column_text(q, 0), (const char *)sqlite3_column_text(q, 1), id);
		total += h_sql_int(db, sql);
	}
	sqlite3_finalize(q);
	sqlite3_close(d);
	/* the spectra's lines name their spectrum, not the run */
	{
		char sql[200];

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM spectrum_bins WHERE spectrum_id IN"
			 " (SELECT id FROM spectra WHERE run_id = %lld)", id);
		total += h_sql_int(db, sql);
	}
	return total;
}

static void test_delete(void **s)
{
	char *out, *err;
	long long keep = rows_of(2), child;

	(void)s;
	assert_true(rows_of(1) > 1000 && keep > 1000);
	/* without --yes: said, nothing done */
	assert_int_equal(ctl(&out, &err, (char *[]){ "delete", "1", NULL }), 2);
	assert_non_null(strstr(err, "run 1 of wheel W-17"));
	assert_non_null(strstr(err, "say --yes"));
	free(out), free(err);
	/* a run reprocessed from it: refused, naming it */
	assert_int_equal(ctl(&out, &err, (char *[]){ "reprocess", "1", NULL }), 0);
	free(out), free(err);
	child = h_sql_int(db, "SELECT max(id) FROM runs WHERE parent_run_id = 1");
	assert_true(child > 2);
	assert_int_equal(ctl(&out, &err, (char *[]){ "delete", "1", "--yes", NULL }), 1);
	{
		char want[96];

		snprintf(want, sizeof(want), "refused: run %lld was reprocessed from it", child);
		if (!strstr(err, want))
			fail_msg("stderr: %s", err);
	}
	free(out), free(err);
	assert_true(rows_of(1) > 1000);
	/* the child, then the parent: nothing of either is left, run 2 is as it was */
	{
		char id[24];

		snprintf(id, sizeof(id), "%lld", child);
		assert_int_equal(ctl(&out, &err, (char *[]){ "delete", id, "--yes", NULL }), 0);
		free(out), free(err);
		assert_int_equal(rows_of(child), 0);
	}
	assert_int_equal(ctl(&out, &err, (char *[]){ "delete", "1", "--yes", "--json", NULL }), 0);
	assert_string_equal(out, "{\"deleted\": 1}\n");
	free(out), free(err);
	assert_int_equal(rows_of(1), 0);
	assert_int_equal(rows_of(2), keep);
	assert_int_equal(h_sql_int(db, "PRAGMA foreign_key_check"), -1);	/* no row: consistent */
	/* no such run */
	assert_int_equal(ctl(&out, &err, (char *[]){ "delete", "1", "--yes", NULL }), 1);
	assert_non_null(strstr(err, "no run 1 in the database"));
	free(out), free(err);
}

static void test_annotate(void **s)
{
	char *out, *err;

	(void)s;
	assert_int_equal(ctl(&out, &err, (char *[]){ "annotate", "2", NULL }), 2);
	assert_non_null(strstr(err, "--wheel ID and/or --notes TEXT"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "annotate", "2", "--wheel", "", NULL }), 2);
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "annotate", "2", "--wheel", "W-81", "--notes",
						 "tread re-profiled", NULL }), 0);
	assert_non_null(strstr(out, "run 2: wheel W-18 -> W-81\n"));
	free(out), free(err);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE id = 2 AND wheel = 'W-81'"
				   " AND notes = 'tread re-profiled'"), 1);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM run_edits WHERE run_id = 2 AND field = 'wheel'"
				   " AND old_value = 'W-18' AND new_value = 'W-81'"), 1);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM run_edits WHERE run_id = 2 AND field = 'notes'"
				   " AND old_value IS NULL AND new_value = 'tread re-profiled'"), 1);
	/* found under its new id, not its old one */
	assert_int_equal(ctl(&out, &err, (char *[]){ "runs", "--wheel", "W-81", "--json", NULL }), 0);
	assert_non_null(strstr(out, "\"id\": 2,"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "runs", "--wheel", "W-18", NULL }), 0);
	assert_non_null(strstr(out, "no runs"));
	free(out), free(err);
	/* show: the history, oldest first */
	assert_int_equal(ctl(&out, &err, (char *[]){ "show", "2", NULL }), 0);
	assert_non_null(strstr(out, "  changed:\n"));
	assert_non_null(strstr(out, "  wheel   W-18              W-81\n"));
	assert_non_null(strstr(out, "  notes   -                 tread re-profiled\n"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "show", "2", "--json", NULL }), 0);
	assert_non_null(strstr(out, "\"field\": \"wheel\", \"old_value\": \"W-18\", \"new_value\": \"W-81\""));
	free(out), free(err);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_delete),
		cmocka_unit_test(test_annotate),
	};

	return cmocka_run_group_tests_name("edit", tests, setup, teardown);
}
