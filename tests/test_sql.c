/*
 * test_sql.c - the SQL contract of docs/schema.md: the views have exactly
 * their documented columns, and every example query of the document runs
 * against a database made by impactd and answers with rows.
 */
#include "harness.h"

#include "recblob.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *dir;
static char db[600];

static int replay(const char *name, const char *file, const char *wheel)
{
	char exe[512], path[1024], conf[1024];
	char *argv[] = { exe, "--replay", path, "--config", conf, "--db", db, "--wheel",
			 (char *)wheel, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(path, sizeof(path), "%s/%s", GEN_DIR, file);
	snprintf(conf, sizeof(conf), "%s/%s.conf", FIXTURE_DIR, name);
	return h_run(argv, NULL, NULL);
}

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/sql.db", dir);
	if (replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", "W-17") != 0 ||
	    replay("wheel_2acc_51k2", "wheel_2acc_51k2.flac", "W-17") != 0 ||
	    replay("wheel_model_offsets", "wheel_model_offsets.wav", "W-18") != 0)
		return -1;
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

static void test_view_columns(void **s)
{
	static const struct { const char *view, *cols; } v[] = {
		{ "run_summary", "run_id,wheel,started_at,source,sample_rate,block,window,accepted,rejected,stored_at,"
				 "stand,uuid" },
		{ "spectrum_lines", "run_id,wheel,channel,quantity,frequency_hz,magnitude,phase_deg,coherence" },
		{ "peak_list", "run_id,wheel,channel,kind,frequency_hz,level_db,damping_ratio" },
	};
	sqlite3 *d;

	(void)s;
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	for (size_t i = 0; i < sizeof(v) / sizeof(v[0]); i++) {
		char sql[128], got[512] = "";
		sqlite3_stmt *st;

		snprintf(sql, sizeof(sql), "SELECT * FROM %s LIMIT 1", v[i].view);
		assert_int_equal(sqlite3_prepare_v2(d, sql, -1, &st, NULL), SQLITE_OK);
		for (int c = 0; c < sqlite3_column_count(st); c++) {
			strcat(got, c ? "," : "");
			strcat(got, sqlite3_column_name(st, c));
		}
		assert_string_equal(got, v[i].cols);
		assert_int_equal(sqlite3_step(st), SQLITE_ROW);
		sqlite3_finalize(st);
	}
	sqlite3_close(d);
}

static void test_documented_queries(void **s)
{
	char path[1024], *doc, *p;
	sqlite3 *d;
	int queries = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/../docs/schema.md", FIXTURE_DIR);
	doc = h_slurp(path);
	assert_non_null(doc);
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	for (p = strstr(doc, "```sql\n"); p; p = strstr(p, "```sql\n")) {
		char *q = p + 7, *end = strstr(q, "```");
		sqlite3_stmt *st;
		int rows = 0, rc;

		assert_non_null(end);
		*end = '\0';
		if (sqlite3_prepare_v2(d, q, -1, &st, NULL) != SQLITE_OK)
			fail_msg("docs/schema.md query does not prepare: %s\n%s", sqlite3_errmsg(d), q);
		while ((rc = sqlite3_step(st)) == SQLITE_ROW)
			rows++;
		if (rc != SQLITE_DONE)
			fail_msg("docs/schema.md query fails: %s\n%s", sqlite3_errmsg(d), q);
		sqlite3_finalize(st);
		if (rows == 0)
			fail_msg("docs/schema.md query answers nothing:\n%s", q);
		queries++;
		p = end + 3;
	}
	assert_true(queries >= 6);
	sqlite3_close(d);
	free(doc);
}

/* The schema's identity and version are what the document says. */
static void test_schema_identity(void **s)
{
	sqlite3 *d;
	sqlite3_stmt *st;

	(void)s;
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "PRAGMA user_version", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	assert_int_equal(sqlite3_column_int(st, 0), 11);
	sqlite3_finalize(st);
	sqlite3_prepare_v2(d, "PRAGMA application_id", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	assert_int_equal(sqlite3_column_int(st, 0), 0x494d5044);
	sqlite3_finalize(st);
	sqlite3_close(d);
}

/*
 * Put run 1's records back as schema 4 held them: a row per hit and
 * channel, float32 samples. Their values into *floats [hits][nch][block]
 * (malloc'ed), in hit order; returns the hits.
 */
static long records_to_v4(sqlite3 *d, float **floats)
{
	sqlite3_stmt *q, *ins;
	long n = 0, block = h_sql_int(db, "SELECT block FROM runs WHERE id = 1");
	struct recblob *rb;

	assert_true(block > 0);
	assert_int_equal(recblob_create(&rb, 2, (size_t)block, 51200), 0);
	assert_non_null(*floats = malloc(sizeof(float) * 2 * (size_t)block * 64));
	assert_int_equal(sqlite3_exec(d, "CREATE TABLE old_records (run_id INTEGER NOT NULL,"
				      " hit_idx INTEGER NOT NULL, position INTEGER NOT NULL,"
				      " start_frame INTEGER NOT NULL, samples BLOB NOT NULL,"
				      " PRIMARY KEY (run_id, hit_idx, position),"
				      " FOREIGN KEY (run_id, hit_idx) REFERENCES hits(run_id, idx)"
				      " ON DELETE CASCADE) STRICT", NULL, NULL, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(d, "SELECT hit_idx, start_frame, data FROM hit_records"
					    " WHERE run_id = 1 ORDER BY hit_idx", -1, &q, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(d, "INSERT INTO old_records VALUES (1, ?, ?, ?, ?)", -1,
					    &ins, NULL), SQLITE_OK);
	while (sqlite3_step(q) == SQLITE_ROW) {
		float *x = *floats + n * 2 * block;

		assert_true(n < 64);
		assert_int_equal(recblob_decode(rb, sqlite3_column_blob(q, 2),
						(size_t)sqlite3_column_bytes(q, 2), x), 0);
		for (int ch = 1; ch >= 0; ch--) {	/* rows out of position order */
			sqlite3_bind_int(ins, 1, sqlite3_column_int(q, 0));
			sqlite3_bind_int(ins, 2, ch);
			sqlite3_bind_int64(ins, 3, sqlite3_column_int64(q, 1));
			sqlite3_bind_blob(ins, 4, x + ch * block, (int)(sizeof(float) * (size_t)block),
					  SQLITE_STATIC);
			assert_int_equal(sqlite3_step(ins), SQLITE_DONE);
			sqlite3_reset(ins);
		}
		n++;
	}
	sqlite3_finalize(q);
	sqlite3_finalize(ins);
	recblob_destroy(rb);
	assert_true(n > 0);
	assert_int_equal(sqlite3_exec(d, "DROP TABLE hit_records;"
				      "ALTER TABLE old_records RENAME TO hit_records", NULL, NULL, NULL),
			 SQLITE_OK);
	return n;
}

/* Run 1's migrated records hold floats [n][2][block]; run 2's are counts. */
static void check_migrated_records(const char *path, const float *floats, long n)
{
	sqlite3 *d;
	sqlite3_stmt *q;
	long k = 0, block = h_sql_int(path, "SELECT block FROM runs WHERE id = 1");

	assert_int_equal(sqlite3_open_v2(path, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(d, "SELECT run_id, data FROM hit_records WHERE run_id <= 2"
					    " ORDER BY run_id, hit_idx", -1, &q, NULL), SQLITE_OK);
	while (sqlite3_step(q) == SQLITE_ROW) {
		const void *blob = sqlite3_column_blob(q, 1);
		size_t len = (size_t)sqlite3_column_bytes(q, 1);
		struct recblob_info info;

		assert_int_equal(recblob_info(blob, len, &info), 0);
		assert_int_equal(info.nch, 2);
		assert_int_equal(info.frames, block);
		if (sqlite3_column_int(q, 0) == 2) {
			assert_int_equal(info.counts, 2);
			assert_true(len < sizeof(float) * 2 * (size_t)block / 2);
			continue;
		}
		assert_int_equal(info.counts, 0);
		assert_true(k < n);
		assert_int_equal(len, RECBLOB_HEADER + 2 * (RECBLOB_ENTRY + sizeof(float) * (size_t)block));
		for (int ch = 0; ch < 2; ch++)	/* float32 little-endian, after the entries */
			assert_memory_equal((const char *)blob + RECBLOB_HEADER + 2 * RECBLOB_ENTRY +
					    ch * sizeof(float) * (size_t)block,
					    floats + (k * 2 + ch) * block, sizeof(float) * (size_t)block);
		k++;
	}
	sqlite3_finalize(q);
	sqlite3_close(d);
	assert_int_equal(k, n);
}

/*
 * A database of schema 4 (made here by taking the additions of versions 5
 * to 9 back out of a new one): readers refuse it with a clear message, and
 * the next stored run migrates it to 9 in place, keeping what it held: its
 * float32 records too, which reprocess then reads.
 */
static void test_migration_from_v4(void **s)
{
	char old[580], saved[600], out[700], err[700], exe[512], *text;
	char *runs[] = { exe, "--db", old, "runs", NULL };
	char *again[] = { exe, "--db", old, "reprocess", "1", NULL };
	float *floats;
	long nrec;
	sqlite3 *d;

	(void)s;
	snprintf(old, sizeof(old), "%s/v4.db", dir);
	snprintf(out, sizeof(out), "%s/runs.out", dir);
	snprintf(err, sizeof(err), "%s/runs.err", dir);
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	memcpy(saved, db, sizeof(saved));
	snprintf(db, sizeof(db), "%s", old);
	assert_int_equal(replay("wheel_wear_0", "wheel_wear_0.flac", "W-OLD"), 0);
	assert_int_equal(sqlite3_open(old, &d), SQLITE_OK);
	nrec = records_to_v4(d, &floats);
	assert_int_equal(sqlite3_exec(d, "DROP TABLE run_edits; DROP VIEW run_summary;"
				      "DROP INDEX runs_uuid; ALTER TABLE runs DROP COLUMN uuid;"
				      "ALTER TABLE runs DROP COLUMN stand;"
				      "DROP INDEX runs_stored; ALTER TABLE runs DROP COLUMN stored_at;"
				      "CREATE VIEW run_summary AS SELECT id AS run_id, wheel, started_at,"
				      " source, sample_rate, block, window, accepted, rejected FROM runs;"
				      "DROP TABLE stability; DROP TABLE mode_fits;"
				      "DROP TABLE mode_shapes; DROP TABLE modes;"
				      "ALTER TABLE hits DROP COLUMN double_hit_score;"
				      "ALTER TABLE hits DROP COLUMN second_hit_ms;"
				      "DROP TABLE gaps;"
				      "ALTER TABLE hits DROP COLUMN overrode;"
				      "ALTER TABLE runs DROP COLUMN recording;"
				      "ALTER TABLE runs DROP COLUMN notes;"
				      "ALTER TABLE runs DROP COLUMN operator;"
				      "PRAGMA user_version = 4;", NULL, NULL, NULL), SQLITE_OK);
	sqlite3_close(d);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM pragma_table_info('runs') WHERE name = 'operator'"), 0);

	assert_int_equal(h_run(runs, out, err), 1);
	text = h_slurp(err);
	assert_non_null(strstr(text, "schema version 4 is older than this program's (11)"));
	free(text);

	assert_int_equal(replay("wheel_wear_1", "wheel_wear_1.flac", "W-NEW"), 0);
	memcpy(db, saved, sizeof(saved));
	assert_int_equal(h_sql_int(old, "PRAGMA user_version"), 11);
	/* every run has its own version 4 UUID: the old one from the migration, the new one made with it */
	assert_int_equal(h_sql_int(old, "SELECT count(DISTINCT uuid) FROM runs WHERE uuid GLOB"
				   " '[0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f][0-9a-f]-"
				   "[0-9a-f][0-9a-f][0-9a-f][0-9a-f]-4[0-9a-f][0-9a-f][0-9a-f]-[89ab]*'"
				   " AND length(uuid) = 36"), 2);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE id = 1 AND stand IS NULL"), 1);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE id = 2 AND stand IS NOT NULL"), 1);
	/* the old run was stored when its started_at says (the time it had); the new one knows both */
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM run_summary WHERE run_id = 1 AND stored_at = started_at"), 1);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE id = 2 AND stored_at >= started_at"), 1);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM run_edits"), 0);
	/* the new run's modes are stored, the old run has none */
	assert_true(h_sql_int(old, "SELECT count(*) FROM modes WHERE run_id = 2") > 0);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM modes WHERE run_id = 1"), 0);
	/* the old hits have no second-impact figures; the new run's judged hits have them */
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM hits WHERE run_id = 1 AND second_hit_ms IS NOT NULL"), 0);
	assert_true(h_sql_int(old, "SELECT count(*) FROM hits WHERE run_id = 2 AND double_hit_score IS NOT NULL") > 0);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM gaps"), 0);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE recording IS NULL"), 2);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs"), 2);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE id = 1 AND wheel = 'W-OLD'"), 1);
	assert_true(h_sql_int(old, "SELECT count(*) FROM spectrum_bins JOIN spectra ON spectra.id = spectrum_id"
			     " WHERE run_id = 1") > 1000);
	assert_int_equal(h_sql_int(old, "SELECT count(*) FROM runs WHERE operator IS NULL AND notes IS NULL"), 2);
	assert_int_equal(h_run(runs, out, err), 0);
	/* the float32 records are one blob per hit now, bit for bit; the new run's are counts */
	check_migrated_records(old, floats, nrec);
	free(floats);
	assert_int_equal(h_run(again, out, err), 0);	/* run 3: the old run's records analysed again */
	assert_int_equal(h_same_rows(old, "SELECT hit_idx, start_frame, data FROM hit_records"
				     " WHERE run_id = ? ORDER BY hit_idx", 1, 3), nrec);
	assert_int_equal(h_same_rows(old, "SELECT channel, kind, frequency_hz, level_db FROM peaks"
				     " WHERE run_id = ? ORDER BY channel, frequency_hz", 1, 3),
			 h_sql_int(old, "SELECT count(*) FROM peaks WHERE run_id = 1"));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_view_columns),
		cmocka_unit_test(test_documented_queries),
		cmocka_unit_test(test_schema_identity),
		cmocka_unit_test(test_migration_from_v4),
	};

	return cmocka_run_group_tests_name("sql", tests, setup, teardown);
}
