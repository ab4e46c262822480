/*
 * test_pg.c - the workshop's central store on a real PostgreSQL 15 server
 * of the test's own (initdb in a temporary directory, Unix socket only, an
 * unprivileged user): three stands' stores, each from another fixture,
 * synced into it; runs, peaks and spectrum --band read from it equal the
 * same commands on each stand's file, row for row (but the run's id, the
 * central store's own); a second sync adds nothing; a sync killed midway
 * and run again leaves every run whole, exactly once (counted by psql, an
 * independent client); a daemon with [sync] url stores its session while
 * the server is down, and the run arrives when it is back. Skipped, and
 * counted so, without the server's programs.
 */
#include "harness.h"

#include <errno.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

static const char *dir;
static char url[700], impactd[512], impactctl[512];
static int daemon_pid;		/* test_daemon_pushes', killed at teardown whatever happened */
static bool have_server;

/* The three stands: a stand's name, its fixture, the wheel it measured. */
static const struct { const char *stand, *fixture, *wheel; } stands[] = {
	{ "stand-a", "wheel_2acc_51k2", "W-17" },
	{ "stand-b", "wheel_hammer_25k6", "W-17" },
	{ "stand-c", "wheel_noisy_2acc_25k6", "W-20" },
};
#define NSTANDS (sizeof(stands) / sizeof(stands[0]))

static void stand_db(size_t i, char *db, size_t len)
{
	snprintf(db, len, "%s/%s.db", dir, stands[i].stand);
}

/* Replay fixture into db as stand, wheel; 0 or the exit status. */
static int replay_as(const char *fixture, const char *db, const char *stand, const char *wheel)
{
	struct h_fix fx;
	char file[700], conf[700], set[128];
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", (char *)db, "--wheel",
			 (char *)wheel, "--set", set, "--quiet", NULL };

	h_fix_load(&fx, fixture);
	snprintf(file, sizeof(file), "%s/%s", GEN_DIR, fx.output);
	snprintf(conf, sizeof(conf), "%s/%s.conf", FIXTURE_DIR, fixture);
	snprintf(set, sizeof(set), "store.stand=%s", stand);
	return h_run(argv, NULL, NULL);
}

/* impactctl --db db ARGS..., stdout into *out (malloc'ed); the exit status. */
static int ctl(const char *db, char **out, const char *a1, const char *a2, const char *a3, const char *a4,
	       const char *a5, const char *a6)
{
	char o[700], e[700];
	char *argv[] = { impactctl, "--db", (char *)db, (char *)a1, (char *)a2, (char *)a3, (char *)a4,
			 (char *)a5, (char *)a6, NULL };
	int rc;

	snprintf(o, sizeof(o), "%s/ctl.out", dir);
	snprintf(e, sizeof(e), "%s/ctl.err", dir);
	rc = h_run(argv, o, e);
	*out = h_slurp(o);
	if (rc != 0) {
		char *err = h_slurp(e);

		fprintf(stderr, "impactctl %s %s: %s", a1, a2 ? a2 : "", err ? err : "");
		free(err);
	}
	return rc;
}

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(impactd, sizeof(impactd), "%s/impactd", BUILD_DIR);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	have_server = h_pg_start(dir, url, sizeof(url)) == 0;
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_kill(daemon_pid);
	if (have_server)
		h_pg_stop(dir);
	h_rmdir(dir);
	return 0;
}

#define NEED_SERVER() do { \
		if (!have_server) { \
			printf("    skipped: no PostgreSQL 15 server programs (/usr/lib/postgresql/15/bin)\n"); \
			skip(); \
		} \
	} while (0)

/* A CSV's rows with the first column (the run id) cut off, and the line order kept. */
static char *without_ids(const char *csv)
{
	char *out = calloc(1, strlen(csv) + 1), *o = out;

	for (const char *l = csv; *l;) {
		const char *nl = strchr(l, '\n'), *comma = strchr(l, ',');
		size_t len = nl ? (size_t)(nl - l) + 1 : strlen(l);

		if (comma && comma < l + len) {
			memcpy(o, comma, (size_t)(l + len - comma));
			o += l + len - comma;
		}
		l += len;
	}
	return out;
}

/* The central id of the run whose uuid is u, -1 for none. */
static long long central_id(const char *u)
{
	char sql[200];

	snprintf(sql, sizeof(sql), "SELECT id FROM runs WHERE uuid = '%s'", u);
	return h_pg_int(url, sql);
}

/* Each stand's runs: read from the central store, the same rows as from the stand's own file. */
static void compare_stand(size_t i)
{
	char db[700], *local, *central, *a, *b;

	stand_db(i, db, sizeof(db));
	assert_int_equal(ctl(db, &local, "runs", "--csv", NULL, NULL, NULL, NULL), 0);
	assert_int_equal(ctl(url, &central, "runs", "--csv", NULL, NULL, NULL, NULL), 0);
	/* every row of the stand's list is in the central list, under another id */
	a = without_ids(local), b = without_ids(central);
	for (char *l = strchr(a, '\n') + 1, *nl; l && *l; l = nl + 1) {
		nl = strchr(l, '\n');
		*nl = '\0';
		if (strstr(b, l) == NULL)
			fail_msg("%s's run is not in the central store's list:\n%s\n--\n%s", stands[i].stand, l, b);
	}
	free(a), free(b), free(central);
	/* each run's peaks and a band of its spectrum: the same bytes, by its central id */
	for (char *l = strchr(local, '\n') + 1; l && *l; l = strchr(l, '\n') + 1) {
		char id[16], cid[24], *u = strstr(l, ","), uuid[40] = "";
		char *p1, *p2;
		long long c;

		snprintf(id, sizeof(id), "%.*s", (int)(u - l), l);
		{	/* the uuid is the last column */
			char *end = strchr(l, '\n'), *last = end;

			while (last > l && last[-1] != ',')
				last--;
			snprintf(uuid, sizeof(uuid), "%.*s", (int)(end - last), last);
		}
		assert_true((c = central_id(uuid)) > 0);
		snprintf(cid, sizeof(cid), "%lld", c);
		assert_int_equal(ctl(db, &p1, "peaks", id, "--csv", NULL, NULL, NULL), 0);
		assert_int_equal(ctl(url, &p2, "peaks", cid, "--csv", NULL, NULL, NULL), 0);
		assert_true(strlen(p1) > 100);
		assert_string_equal(p1, p2);
		free(p1), free(p2);
		assert_int_equal(ctl(db, &p1, "spectrum", id, "--channel", "radial", "--band", "900:1400"), 0);
		assert_int_equal(ctl(url, &p2, "spectrum", cid, "--channel", "radial", "--band", "900:1400"), 0);
		assert_true(strlen(p1) > 1000);
		assert_string_equal(p1, p2);
		free(p1), free(p2);
		if (!strchr(l, '\n'))
			break;
	}
	free(local);
}

/* The uuid of run id of the stand's store db, into out [40]. */
static void local_uuid(const char *db, int id, char *out)
{
	char sql[100], path[800];
	char *q[] = { "/usr/bin/sqlite3", (char *)db, sql, NULL };
	FILE *f;

	snprintf(sql, sizeof(sql), "SELECT uuid FROM runs WHERE id = %d", id);
	snprintf(path, sizeof(path), "%s/uuid.txt", dir);
	assert_int_equal(h_run(q, path, NULL), 0);
	f = fopen(path, "r");
	assert_non_null(fgets(out, 40, f));
	fclose(f);
	out[strcspn(out, "\n")] = '\0';
}

/* The two files' bytes are the same. */
static void same_files(const char *a, const char *b)
{
	char *x = h_slurp(a), *y = h_slurp(b);

	assert_non_null(x);
	assert_non_null(y);
	assert_true(strlen(x) > 100);
	if (strcmp(x, y) != 0)
		fail_msg("%s and %s differ", a, b);
	free(x), free(y);
}

/* diff, export and plot of stand a's two runs: the same from the central store as from the stand's file. */
static void compare_more(void)
{
	char db[700], fa[800], fb[800], ida[2][24], idc[2][24], *out, *o2;

	stand_db(0, db, sizeof(db));
	for (int k = 0; k < 2; k++) {
		char uuid[40];

		snprintf(ida[k], sizeof(ida[k]), "%d", k + 1);
		local_uuid(db, k + 1, uuid);
		snprintf(idc[k], sizeof(idc[k]), "%lld", central_id(uuid));
	}
	assert_int_equal(ctl(db, &out, "diff", ida[0], ida[1], "--csv", NULL, NULL), 0);
	assert_int_equal(ctl(url, &o2, "diff", idc[0], idc[1], "--csv", NULL, NULL), 0);
	assert_true(strlen(out) > 100);
	assert_string_equal(out, o2);
	free(out), free(o2);
	snprintf(fa, sizeof(fa), "%s/a.csv", dir);
	snprintf(fb, sizeof(fb), "%s/b.csv", dir);
	assert_int_equal(ctl(db, &out, "export", ida[1], "--format", "csv", "-o", fa), 0);
	free(out);
	assert_int_equal(ctl(url, &out, "export", idc[1], "--format", "csv", "-o", fb), 0);
	free(out);
	same_files(fa, fb);
#if !defined(__SANITIZE_THREAD__)	/* pango's font threads race in fontconfig, which TSan reports */
	snprintf(fb, sizeof(fb), "%s/b.svg", dir);
	assert_int_equal(ctl(url, &out, "plot", idc[0], idc[1], "-o", fb, NULL), 0);
	free(out);
	out = h_slurp(fb);
	assert_non_null(out);
	assert_non_null(strstr(out, "<svg"));	/* the two runs' figure, drawn from the central store */
	free(out);
#endif
}

static void test_three_stands(void **state)
{
	char db[700], *out;
	long long rows;

	(void)state;
	NEED_SERVER();
	for (size_t i = 0; i < NSTANDS; i++) {
		stand_db(i, db, sizeof(db));
		assert_int_equal(replay_as(stands[i].fixture, db, stands[i].stand, stands[i].wheel), 0);
		if (i == 0)	/* stand a measured the wheel twice */
			assert_int_equal(replay_as("wheel_wear_1", db, stands[i].stand, stands[i].wheel), 0);
		assert_int_equal(ctl(db, &out, "sync", "--to", url, NULL, NULL, NULL), 0);
		assert_string_equal(out, i == 0 ? "2 runs pushed, 0 already there\n" : "1 run pushed, 0 already there\n");
		free(out);
	}
	assert_int_equal(h_pg_int(url, "SELECT count(*) FROM runs"), 4);
	assert_int_equal(h_pg_int(url, "SELECT count(DISTINCT stand) FROM runs"), 3);
	for (size_t i = 0; i < NSTANDS; i++)
		compare_stand(i);
	compare_more();

	/* again: nothing more, not a row */
	rows = h_pg_int(url, "SELECT (SELECT count(*) FROM spectrum_bins) + (SELECT count(*) FROM hits)"
			     " + (SELECT count(*) FROM peaks) + (SELECT count(*) FROM hit_records)");
	assert_true(rows > 10000);
	for (size_t i = 0; i < NSTANDS; i++) {
		stand_db(i, db, sizeof(db));
		assert_int_equal(ctl(db, &out, "sync", "--to", url, NULL, NULL, NULL), 0);
		assert_string_equal(out, i == 0 ? "0 runs pushed, 2 already there\n" : "0 runs pushed, 1 already there\n");
		free(out);
	}
	assert_int_equal(h_pg_int(url, "SELECT (SELECT count(*) FROM spectrum_bins) + (SELECT count(*) FROM hits)"
				       " + (SELECT count(*) FROM peaks) + (SELECT count(*) FROM hit_records)"), rows);

	/* the fleet's view of W-17: the runs of both stands that measured it, each with its modes */
	assert_int_equal(ctl(url, &out, "trend", "--wheel", "W-17", "--csv", NULL, NULL), 0);
	{
		long long ids[8];
		int n = 0, lines = 0;

		for (char *l = strchr(out, '\n'); l && l[1]; l = strchr(l + 1, '\n')) {
			long long id = strtoll(strchr(l + 1, ',') + 1, NULL, 10);
			int k;

			for (k = 0; k < n && ids[k] != id; k++)
				;
			if (k == n && n < 8)
				ids[n++] = id;
			lines++;
		}
		assert_int_equal(n, 3);
		assert_true(lines >= 3 * 6);	/* six modes at least in every run */
		for (int k = 0; k < n; k++) {
			char sql[100];

			snprintf(sql, sizeof(sql), "SELECT count(*) FROM runs WHERE id = %lld AND wheel = 'W-17'", ids[k]);
			assert_int_equal(h_pg_int(url, sql), 1);
		}
	}
	free(out);
	assert_int_equal(h_pg_int(url, "SELECT count(*) FROM run_summary WHERE wheel = 'W-17'"), 3);
}

/* Row counts of every table of the run uuid, local (SQLite) and central (psql), must agree. */
static void same_counts(const char *db, const char *uuid)
{
	static const char *const tables[] = { "channels", "hits", "hit_channels", "spectra", "peaks",
					      "predictions", "hit_records", "modes", "mode_shapes", "stability" };

	for (size_t t = 0; t < sizeof(tables) / sizeof(tables[0]); t++) {
		char sql[300];
		long long here, there;

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM %s WHERE run_id = (SELECT id FROM runs WHERE uuid = '%s')",
			 tables[t], uuid);
		here = h_sql_int(db, sql);
		there = h_pg_int(url, sql);
		if (here != there)
			fail_msg("run %s, %s: %lld rows here, %lld in the central store", uuid, tables[t], here, there);
	}
	{
		char sql[300];

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM spectrum_bins WHERE spectrum_id IN (SELECT s.id FROM"
			 " spectra s JOIN runs r ON r.id = s.run_id WHERE r.uuid = '%s')", uuid);
		assert_int_equal(h_sql_int(db, sql), h_pg_int(url, sql));
	}
}

static void test_killed_sync(void **state)
{
	char db[700], o[700], e[700], *out;
	char *argv[] = { impactctl, "--db", db, "sync", "--to", url, NULL };
	enum { RUNS = 10 };
	long long seen = 0;
	int pid, status;

	(void)state;
	NEED_SERVER();
	snprintf(db, sizeof(db), "%s/killed.db", dir);
	for (int i = 0; i < RUNS; i++)
		assert_int_equal(replay_as("wheel_2acc_51k2", db, "stand-k", "W-K"), 0);
	snprintf(o, sizeof(o), "%s/killed.out", dir);
	snprintf(e, sizeof(e), "%s/killed.err", dir);
	pid = h_spawn(argv, o, e, NULL);
	for (int i = 0; i < 3000 && seen < 2; i++) {	/* two runs there: kill it in the third */
		usleep(2000);
		seen = h_pg_int(url, "SELECT count(*) FROM runs WHERE stand = 'stand-k'");
	}
	kill(pid, SIGKILL);
	waitpid(pid, &status, 0);
	seen = h_pg_int(url, "SELECT count(*) FROM runs WHERE stand = 'stand-k'");
	if (!(seen >= 2 && seen < RUNS))
		fail_msg("the sync was not killed midway: %lld of %d runs there", seen, RUNS);
	/* what is there is whole */
	assert_int_equal(h_pg_int(url, "SELECT count(*) FROM runs r WHERE stand = 'stand-k' AND NOT EXISTS"
				       " (SELECT 1 FROM hits h WHERE h.run_id = r.id)"), 0);
	assert_int_equal(ctl(db, &out, "sync", "--to", url, NULL, NULL, NULL), 0);
	free(out);
	assert_int_equal(h_pg_int(url, "SELECT count(*) FROM runs WHERE stand = 'stand-k'"), RUNS);
	assert_int_equal(h_pg_int(url, "SELECT count(DISTINCT uuid) FROM runs WHERE stand = 'stand-k'"), RUNS);
	for (int i = 1; i <= RUNS; i++) {
		char uuid[40];

		local_uuid(db, i, uuid);
		same_counts(db, uuid);
	}
}

/* A URL with a password is refused before any connection; so is a server that is not there. */
static void test_refusals(void **state)
{
	char db[700], *out, bad[800];

	(void)state;
	NEED_SERVER();
	char err[700], *e;

	stand_db(0, db, sizeof(db));
	snprintf(err, sizeof(err), "%s/ctl.err", dir);
	snprintf(bad, sizeof(bad), "postgresql://impactd:secret@localhost/postgres");
	assert_int_equal(ctl(db, &out, "sync", "--to", bad, NULL, NULL, NULL), 1);
	free(out);
	e = h_slurp(err);	/* refused before any connection, and the secret not repeated */
	assert_non_null(strstr(e, "the URL holds a password: put it in ~/.pgpass"));
	assert_null(strstr(e, "secret"));
	assert_null(strstr(e, "cannot connect"));
	free(e);
	assert_int_equal(ctl(bad, &out, "runs", NULL, NULL, NULL, NULL, NULL), 1);
	free(out);
	snprintf(bad, sizeof(bad), "postgresql:///postgres?host=%s/nowhere&user=impactd", dir);
	assert_int_equal(ctl(db, &out, "sync", "--to", bad, NULL, NULL, NULL), 1);
	free(out);
	e = h_slurp(err);
	assert_non_null(strstr(e, "cannot connect"));
	free(e);
	/* the configuration refuses one too, naming the key */
	{
		char conf[700], *argv[] = { impactd, "--check-config", conf, NULL };
		FILE *f;

		snprintf(conf, sizeof(conf), "%s/pw.conf", dir);
		f = fopen(conf, "w");
		fputs("[sync]\nurl = postgresql://stand:hunter2@db/workshop\n", f);
		fclose(f);
		assert_int_equal(h_run(argv, NULL, err), 2);
		e = h_slurp(err);
		assert_non_null(strstr(e, "pw.conf:2: [sync] url: holds a password"));
		assert_null(strstr(e, "hunter2"));
		free(e);
	}
}

/* The daemon pushes each stored run; with the server down the session is stored all the same. */
static void test_daemon_pushes(void **state)
{
	char sock[700], db[700], err[700], file[800], s1[900], s2[900], s3[64], *log;
	char conf[700], ctl_out[700];
	char *argv[] = { impactd, "--config", conf, "--socket", sock, "--db", db, "--set", s1, "--set", s2,
			 "--set", s3, NULL };
	char *start[] = { impactctl, "--socket", sock, "start", "--wheel", "W-D", "--averages", "2", NULL };
	struct h_fix fx;
	int i;

	(void)state;
	NEED_SERVER();
	h_fix_load(&fx, "wheel_2acc_51k2");
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	snprintf(file, sizeof(file), "%s/%s", GEN_DIR, fx.output);
	snprintf(sock, sizeof(sock), "%s/d.sock", dir);
	snprintf(db, sizeof(db), "%s/daemon.db", dir);
	snprintf(err, sizeof(err), "%s/daemon.err", dir);
	snprintf(ctl_out, sizeof(ctl_out), "%s/start.out", dir);
	snprintf(s1, sizeof(s1), "acquisition.file=%s", file);
	snprintf(s2, sizeof(s2), "sync.url=%s", url);
	snprintf(s3, sizeof(s3), "store.stand=stand-d");
	h_pg_stop(dir);		/* the central store is away */
	daemon_pid = h_spawn(argv, NULL, err, NULL);
	for (i = 0; i < 500 && !h_exists(sock); i++)
		usleep(10000);
	assert_int_equal(h_run(start, ctl_out, NULL), 0);
	for (i = 0; i < 300 && h_sql_try(db, "SELECT count(*) FROM runs WHERE wheel = 'W-D'") != 1; i++)
		usleep(100000);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE wheel = 'W-D' AND accepted = 2"), 1);
	sleep(2);	/* a try or two more, in vain */
	assert_int_equal(h_pg_resume(dir), 0);
	for (i = 0; i < 450 && h_pg_int(url, "SELECT count(*) FROM runs WHERE wheel = 'W-D'") != 1; i++)
		usleep(100000);
	assert_int_equal(h_pg_int(url, "SELECT count(*) FROM runs WHERE wheel = 'W-D' AND stand = 'stand-d'"
				       " AND accepted = 2"), 1);
	kill(daemon_pid, SIGTERM);
	waitpid(daemon_pid, NULL, 0);
	daemon_pid = 0;
	log = h_slurp(err);
	if (!strstr(log, "sync: the central store cannot take the runs now") ||
	    !strstr(log, "session stored as run 1") || !strstr(log, "pushed to the central store (reached again)"))
		fail_msg("the daemon's log:\n%s", log);
	{	/* said once per outage, not at every try */
		int n = 0;

		for (char *p = strstr(log, "cannot take the runs"); p; p = strstr(p + 1, "cannot take the runs"))
			n++;
		assert_int_equal(n, 1);
	}
	free(log);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_three_stands),
		cmocka_unit_test(test_killed_sync),
		cmocka_unit_test(test_refusals),
		cmocka_unit_test(test_daemon_pushes),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
