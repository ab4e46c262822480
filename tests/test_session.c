/*
 * test_session.c - measurement sessions end to end: impactd in daemon
 * mode replays a generated fixture paced in real time, impactctl starts a
 * session, a watcher sees one line per hit, status shows the progress, the
 * session completes at its target and is stored; the stored run equals
 * `impactd --replay` of the same fixture with the same target, verdicts
 * and spectra bit for bit. Then stop mid-session (stored), abort
 * (discarded), and SIGTERM mid-session (stored, as configured).
 */
#include "harness.h"

#include "cfg.h"
#include "recblob.h"
#include "spec.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static const char *dir;
static char sock[256], conf[256], errlog[256], db[256];
static pid_t pid, wpid;

static int ctl(char **out, char **err, char *const args[])
{
	return h_impactctl(sock, dir, out, err, args);
}

static int watcher(void)
{
	return h_ctl_connect(sock, "{\"v\":1,\"cmd\":\"watch\"}\n");
}

static long long count(const char *sql)
{
	return h_sql_int(db, sql);
}

static void start_daemon(void)
{
	char exe[512];
	char *argv[] = { exe, "--config", conf, "--socket", sock, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	pid = h_spawn(argv, NULL, errlog, NULL);
	for (int i = 0; i < 200 && !h_exists(sock); i++)
		usleep(25000);
	assert_true(h_exists(sock));
}

static int setup(void **state)
{
	FILE *in, *out;
	char src[600], line[512];

	(void)state;
	dir = h_tmpdir();
	snprintf(sock, sizeof(sock), "%s/ctl.sock", dir);
	snprintf(conf, sizeof(conf), "%s/session.conf", dir);
	snprintf(errlog, sizeof(errlog), "%s/daemon.err", dir);
	snprintf(db, sizeof(db), "%s/s.db", dir);
	/* the fixture's own configuration, with its recording and this database */
	snprintf(src, sizeof(src), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	in = fopen(src, "r");
	out = fopen(conf, "w");
	if (!in || !out)
		return -1;
	while (fgets(line, sizeof(line), in)) {
		fputs(line, out);
		if (strncmp(line, "[acquisition]", 13) == 0)
			fprintf(out, "file = %s/wheel_2acc_51k2.flac\n", GEN_DIR);
	}
	fprintf(out, "\n[store]\ndb = %s\n\n[daemon]\nrecord_dir = %s/rec\n", db, dir);
	fclose(in);
	fclose(out);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_kill(pid);
	h_kill(wpid);
	h_rmdir(dir);
	return 0;
}

/*
 * A session is not started into a store that could not take it at its end
 * (it would be measured, then lost): a database of a newer schema is
 * refused at start, with the reason, and left as it was.
 */
static void test_start_checks_the_store(void **state)
{
	char *out, *err, *before, *after;
	sqlite3 *h;

	(void)state;
	assert_int_equal(sqlite3_open(db, &h), SQLITE_OK);
	assert_int_equal(sqlite3_exec(h, "PRAGMA application_id = 1229803588; PRAGMA user_version = 99;"
				      "CREATE TABLE runs (id INTEGER PRIMARY KEY)", NULL, NULL, NULL), SQLITE_OK);
	sqlite3_close(h);
	before = h_slurp(db);
	start_daemon();
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-X", NULL }), 1);
	if (strstr(err, "cannot be written (not an impactd database this program can write): "
		    "no session started") == NULL)
		fail_msg("impactctl start: %s", err);
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", "--json", NULL }), 0);
	assert_non_null(strstr(out, "\"state\":\"idle\""));
	free(out), free(err);
	after = h_slurp(db);
	assert_memory_equal(before, after, 4096);	/* the header page, untouched */
	free(before), free(after);
	h_kill(pid);
	pid = 0;
	unlink(sock);	/* killed: its socket file stays, and the next daemon is waited for by it */
	unlink(db);
}

static double now_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* Start a session for wheel and let it take a few hits. */
static void start_a_while(const char *wheel)
{
	char *out, *err;

	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", (char *)wheel, NULL }), 0);
	free(out), free(err);
	sleep(3);
}

/* Ask the session to stop, on a connection of its own: its reply comes when the run is kept. */
static int ask_stop(void)
{
	return h_ctl_connect(sock, "{\"v\":1,\"cmd\":\"stop\"}\n");
}

/*
 * Rows of sql (a format with %s the schema, %lld the run) that run a of db
 * and run b of the file other do not share, both ways; -1 on error.
 */
static long long differ(const char *other, const char *sql, long long a, long long b)
{
	char qa[600], qb[600], q[2600];
	sqlite3 *h;
	sqlite3_stmt *st;
	long long n = -1;

	snprintf(qa, sizeof(qa), sql, "main.", a);
	snprintf(qb, sizeof(qb), sql, "other.", b);
	snprintf(q, sizeof(q), "SELECT (SELECT count(*) FROM (%s EXCEPT %s))"
		 " + (SELECT count(*) FROM (%s EXCEPT %s))", qa, qb, qb, qa);
	assert_int_equal(sqlite3_open(db, &h), SQLITE_OK);
	snprintf(qa, sizeof(qa), "ATTACH DATABASE '%s' AS other", other);
	assert_int_equal(sqlite3_exec(h, qa, NULL, NULL, NULL), SQLITE_OK);
	if (sqlite3_prepare_v2(h, q, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", q, sqlite3_errmsg(h));
	if (sqlite3_step(st) == SQLITE_ROW)
		n = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	sqlite3_close(h);
	return n;
}

/*
 * impactctl import: the spill's run into a store that cannot take it (an
 * error naming it, nothing written), then into a usable one (every row the
 * same, under a new id after the runs already there), then again (nothing
 * twice).
 */
static void import_spill(const char *spill)
{
	char exe[512], o[600], e[600], *out, *err, sql[800];
	char *argv[] = { exe, "--db", db, "import", (char *)spill, NULL };
	static const char *const tables[] = {
		"SELECT wheel, started_at, source, source_sha256, frames, accepted, rejected, config,"
		" operator, notes, recording FROM %sruns WHERE id = %lld",
		"SELECT position, name, kind, sensitivity, noise_floor FROM %schannels WHERE run_id = %lld",
		"SELECT idx, sample_index, time_s, status, reason, double_hit_ratio FROM %shits"
		" WHERE run_id = %lld",
		"SELECT hit_idx, position, peak FROM %shit_channels WHERE run_id = %lld",
		"SELECT hit_idx, start_frame, data FROM %shit_records WHERE run_id = %lld",
		"SELECT channel, quantity, frequency_hz, magnitude, phase_deg, coherence"
		" FROM %sspectrum_lines WHERE run_id = %lld",
		"SELECT channel, kind, frequency_hz, level_db, damping_ratio, prominence_db FROM %speaks"
		" WHERE run_id = %lld",
		"SELECT direction, n, model, branch, frequency_hz FROM %spredictions WHERE run_id = %lld",
		"SELECT idx, sample_index, kind FROM %sgaps WHERE run_id = %lld",
	};
	long long spill_run = h_sql_int(spill, "SELECT id FROM runs"), lines;

	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(o, sizeof(o), "%s/import.out", dir);
	snprintf(e, sizeof(e), "%s/import.err", dir);
	lines = h_sql_int(spill, "SELECT count(*) FROM spectrum_bins");
	assert_int_equal(h_run(argv, o, e), 1);		/* db is the newer-schema file */
	err = h_slurp(e);
	if (!strstr(err, db) || !strstr(err, "newer"))
		fail_msg("import into a newer store: %s", err);
	free(err);
	unlink(db);
	/* a usable store with a run in it already: the imported one comes after */
	{
		char rexe[512], fix[600], *rargv[] = { rexe, "--replay", fix, "--config", conf, "--db", db,
						       "--wheel", "W-BEFORE", NULL };

		snprintf(rexe, sizeof(rexe), "%s/impactd", BUILD_DIR);
		snprintf(fix, sizeof(fix), "%s/wheel_2acc_51k2.flac", GEN_DIR);
		assert_int_equal(h_run(rargv, NULL, NULL), 0);
	}
	assert_int_equal(h_run(argv, o, e), 0);
	out = h_slurp(o);
	snprintf(sql, sizeof(sql), "%s: 1 run imported as run 2\n", spill);
	assert_string_equal(out, sql);
	free(out);
	for (size_t i = 0; i < sizeof(tables) / sizeof(tables[0]); i++)
		assert_int_equal(differ(spill, tables[i], 2, spill_run), 0);
	assert_true(differ(spill, tables[2], 1, spill_run) > 0);	/* differ can tell */
	assert_true(count("SELECT count(*) FROM hits WHERE run_id = 2") > 0);
	assert_int_equal(count("SELECT count(*) FROM spectrum_lines WHERE run_id = 2"), lines);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE wheel = 'W-SPILL'"), 1);
	/* again: nothing twice */
	assert_int_equal(h_run(argv, o, e), 0);
	out = h_slurp(o);
	snprintf(sql, sizeof(sql), "%s: 0 runs imported, 1 already in the store\n", spill);
	assert_string_equal(out, sql);
	free(out);
	assert_int_equal(count("SELECT count(*) FROM runs"), 2);
	/* a file that is not a database: an error naming it, the store unchanged */
	argv[4] = conf;
	assert_int_equal(h_run(argv, o, e), 1);
	err = h_slurp(e);
	if (!strstr(err, conf))
		fail_msg("import of a configuration file: %s", err);
	free(err);
	assert_int_equal(count("SELECT count(*) FROM runs"), 2);
}

/*
 * The store's trouble at a session's end costs the session nothing: a
 * write lock held for 7 s (past SQLite's 5 s busy timeout) is waited out by
 * retries off the loop, status answers meanwhile, and the stop's reply
 * comes when the run is in; a store that stays unusable gets the run
 * spilled into a database of its own, which impactctl reads.
 */
static void test_store_trouble_at_the_end(void **state)
{
	char line[2048], *out, *err, spill[700];
	sqlite3 *h;
	double t0;
	int fd;

	(void)state;
	start_daemon();
	start_a_while("W-LOCK");
	assert_int_equal(sqlite3_open(db, &h), SQLITE_OK);	/* locked before the session ends */
	assert_int_equal(sqlite3_exec(h, "BEGIN IMMEDIATE", NULL, NULL, NULL), SQLITE_OK);
	fd = ask_stop();
	sleep(1);
	t0 = now_s();
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", "--json", NULL }), 0);
	assert_true(now_s() - t0 < 2.0);	/* the loop does not wait on the store */
	assert_non_null(strstr(out, "\"state\":\"storing\""));
	free(out), free(err);
	assert_string_equal(h_next_line(fd, line, sizeof(line), 100), "");	/* not yet */
	sleep(6);
	sqlite3_exec(h, "ROLLBACK", NULL, NULL, NULL);
	sqlite3_close(h);
	assert_string_equal(h_next_line(fd, line, sizeof(line), 30000), "{\"v\":1,\"ok\":true,\"run_id\":1}");
	close(fd);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE wheel = 'W-LOCK'"), 1);

	/* a store that cannot take it at all: a newer schema, put there mid-session */
	start_a_while("W-SPILL");
	unlink(db);
	assert_int_equal(sqlite3_open(db, &h), SQLITE_OK);
	assert_int_equal(sqlite3_exec(h, "PRAGMA application_id = 1229803588; PRAGMA user_version = 99;"
				      "CREATE TABLE runs (id INTEGER PRIMARY KEY)", NULL, NULL, NULL), SQLITE_OK);
	sqlite3_close(h);
	fd = ask_stop();
	h_next_line(fd, line, sizeof(line), 30000);
	close(fd);
	if (strstr(line, "\"ok\":false") == NULL || strstr(line, "it is kept in ") == NULL)
		fail_msg("stop: %s", line);
	snprintf(spill, sizeof(spill), "%s", strstr(line, "it is kept in ") + 14);
	*strchr(spill, '"') = '\0';
	assert_non_null(strstr(spill, "/rec/"));
	assert_non_null(strstr(spill, "-W-SPILL.spill.db"));
	assert_int_equal(h_sql_int(spill, "SELECT count(*) FROM runs WHERE wheel = 'W-SPILL' AND accepted > 0"), 1);
	import_spill(spill);
	h_kill(pid);
	pid = 0;
	unlink(sock);
	unlink(db);
}

static void test_session_completes_like_replay(void **state)
{
	char buf[2048], *out, *err;
	int w, hits = 0, status;
	bool stored = false;

	(void)state;
	start_daemon();
	{
		char exe[512], o[600], e[600];
		char *argv[] = { exe, "--socket", sock, "watch", NULL };

		snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
		snprintf(o, sizeof(o), "%s/watch.out", dir);
		snprintf(e, sizeof(e), "%s/watch.err", dir);
		wpid = h_spawn(argv, o, e, NULL);
		for (int i = 0; i < 400; i++) {	/* subscribed before the session starts */
			char *text = h_slurp(o);
			bool up = text && strstr(text, "watching ");

			free(text);
			if (up)
				break;
			usleep(25000);
		}
	}
	w = watcher();
	assert_string_equal(h_next_line(w, buf, sizeof(buf), 5000), "{\"v\":1,\"ok\":true,\"watching\":true}");
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-S", "--averages", "3",
						    "--operator", "ann", "--notes", "axle 2, \"left\"", NULL }), 0);
	assert_string_equal(out, "{\"v\":1,\"ok\":true,\"state\":\"armed\",\"wheel\":\"W-S\",\"target\":3}\n");
	free(out), free(err);
	/* a second start while armed is refused */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-T", NULL }), 1);
	assert_non_null(strstr(err, "a session for wheel W-S is running"));
	free(out), free(err);

	/* hits as the fixture has them: accepted, accepted, double hit, accepted; then stored */
	{
		static const char *const expect[] = {
			"\"index\":1,\"time_s\":0.50", "\"index\":2,\"time_s\":2.00",
			"\"index\":3,\"time_s\":3.50", "\"index\":4,\"time_s\":5.00",
		};
		static const char *const verdict[] = {
			"\"status\":\"accepted\",\"reason\":null,\"accepted\":1,\"rejected\":0,\"target\":3",
			"\"status\":\"accepted\",\"reason\":null,\"accepted\":2,\"rejected\":0",
			"\"status\":\"rejected\",\"reason\":\"double_hit\",\"accepted\":2,\"rejected\":1",
			"\"status\":\"accepted\",\"reason\":null,\"accepted\":3,\"rejected\":1",
		};

		while (!stored) {
			const char *l = h_next_line(w, buf, sizeof(buf), 20000);

			assert_true(l[0] != '\0');	/* a line within 20 s */
			if (strstr(l, "\"event\":\"hit\"")) {
				assert_true(hits < 4);
				if (!strstr(l, expect[hits]) || !strstr(l, verdict[hits]))
					fail_msg("hit %d: %s", hits + 1, l);
				hits++;
				if (hits == 3) {	/* a rejected last hit says why */
					assert_int_equal(ctl(&out, &err, (char *[]){ "status", NULL }), 0);
					assert_non_null(strstr(out, "\nlast hit at 3.5000"));
					assert_non_null(strstr(out, " s: rejected (double_hit)\n"));
					free(out), free(err);
				}
				if (hits == 2) {	/* status mid-session shows the progress */
					assert_int_equal(ctl(&out, &err, (char *[]){ "status", NULL }), 0);
					assert_string_equal(out, "armed: wheel W-S, 2/3 accepted, 0 rejected\n"
							    "last hit at 2.0000 s: accepted\n");
					free(out), free(err);
					assert_int_equal(ctl(&out, &err, (char *[]){ "status", "--json", NULL }), 0);
					assert_non_null(strstr(out, "\"state\":\"armed\",\"session\":{\"wheel\":"
								    "\"W-S\",\"accepted\":2,\"rejected\":0,"
								    "\"target\":3}"));
					assert_non_null(strstr(out, "\"last_hit\":{\"time_s\":2.00"));
					free(out), free(err);
				}
			} else {
				assert_string_equal(l, "{\"v\":1,\"event\":\"stored\",\"run_id\":1}");
				stored = true;
			}
		}
	}
	assert_int_equal(hits, 4);
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", "--json", NULL }), 0);
	assert_non_null(strstr(out, "\"state\":\"idle\",\"session\":null"));
	assert_non_null(strstr(out, "\"last_run\":1"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "status", NULL }), 0);
	assert_string_equal(out, "idle; last stored run 1\nlast hit at 5.0000 s: accepted\n");
	free(out), free(err);

	/* stop mid-session: stored, its id in the reply */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-U", NULL }), 0);
	free(out), free(err);
	h_wait_line(w, "\"event\":\"hit\",\"index\":1,", 20000);
	assert_int_equal(ctl(&out, &err, (char *[]){ "stop", NULL }), 0);
	assert_string_equal(out, "{\"v\":1,\"ok\":true,\"run_id\":2}\n");
	free(out), free(err);
	/* abort: discarded */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-V", NULL }), 0);
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, (char *[]){ "abort", NULL }), 0);
	assert_string_equal(out, "{\"v\":1,\"ok\":true,\"discarded\":true}\n");
	free(out), free(err);
	/* SIGTERM mid-session: store_on_term = on (the default) keeps it */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-W", NULL }), 0);
	free(out), free(err);
	h_wait_line(w, "{\"v\":1,\"event\":\"stored\",\"run_id\":2}", 5000);
	h_wait_line(w, "{\"v\":1,\"event\":\"discarded\"}", 5000);
	h_wait_line(w, "\"event\":\"hit\",\"index\":1,", 20000);
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;
	assert_true(WIFEXITED(status));
	assert_int_equal(WEXITSTATUS(status), 0);
	close(w);
	/* impactctl watch, for people: it ends with the daemon, and says so (exit 1) */
	{
		char o[600], *text;

		assert_int_equal(waitpid(wpid, &status, 0), wpid);
		wpid = 0;
		assert_true(WIFEXITED(status));
		assert_int_equal(WEXITSTATUS(status), 1);
		snprintf(o, sizeof(o), "%s/watch.err", dir);
		text = h_slurp(o);
		if (!strstr(text, "watch: ") || !strstr(text, "the daemon went away"))
			fail_msg("watch.err: %s", text);
		free(text);
		snprintf(o, sizeof(o), "%s/watch.out", dir);
		text = h_slurp(o);
		assert_true(strncmp(text, "watching ", 9) == 0);
		if (!strstr(text, "hit 1 at 0.5000 s: accepted; 1/3 accepted [######..............]\n"
			    "hit 2 at 2.0000 s: accepted; 2/3 accepted [#############.......]\n"
			    "hit 3 at 3.5000 s: rejected (double_hit); 2/3 accepted [#############.......]\n"
			    "hit 4 at 5.0000 s: accepted; 3/3 accepted [####################]\n"
			    "session stored as run 1\n"))
			fail_msg("impactctl watch printed:\n%s", text);
		assert_non_null(strstr(text, "session stored as run 2\n"));
		assert_non_null(strstr(text, "session discarded\n"));
		assert_non_null(strstr(text, "session stored as run 3\n"));
		free(text);
	}
	assert_int_equal(count("SELECT count(*) FROM runs"), 3);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE wheel = 'W-V'"), 0);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE id = 3 AND wheel = 'W-W'"), 1);
	/* the session's metadata, with the run; a replay has none */
	assert_int_equal(count("SELECT count(*) FROM runs WHERE id = 1 AND operator = 'ann'"
			       " AND notes = 'axle 2, \"left\"'"), 1);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE id = 2 AND operator IS NULL"
			       " AND notes IS NULL"), 1);
	assert_true(count("SELECT count(*) FROM hits WHERE run_id = 3") >= 1);
	assert_true(count("SELECT count(*) FROM hits WHERE run_id = 2") >= 1);

	/* the completed session equals the replay of the same file with the same target */
	{
		char exe[512];
		char *argv[] = { exe, "--replay", NULL, "--config", conf, "--db", db, "--wheel", "W-S",
				 "--set", "analysis.averages=3", NULL };
		char file[600];

		snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
		snprintf(file, sizeof(file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
		argv[2] = file;
		assert_int_equal(h_run(argv, NULL, NULL), 0);	/* run 4 */
	}
	assert_int_equal(count("SELECT count(*) FROM hits WHERE run_id = 1"), 4);
	assert_int_equal(h_same_rows(db, "SELECT idx, sample_index, time_s, status, reason,"
				     " double_hit_ratio FROM hits WHERE run_id = ? ORDER BY idx LIMIT 4",
				     1, 4), 4);
	assert_true(h_same_rows(db, "SELECT channel, quantity, frequency_hz, magnitude, phase_deg,"
				" coherence FROM spectrum_lines WHERE run_id = ?"
				" ORDER BY channel, quantity, frequency_hz", 1, 4) > 30000);
	assert_true(h_same_rows(db, "SELECT channel, kind, frequency_hz, level_db, damping_ratio"
				" FROM peaks WHERE run_id = ? ORDER BY channel, frequency_hz", 1, 4) > 10);
	assert_int_equal(h_same_rows(db, "SELECT wheel, source_sha256, accepted, averages_target"
				     " FROM runs WHERE id = ?", 1, 4), 1);
	/* the session was fitted when it was stored, as the replay is: the same modes, bit for bit */
	assert_true(h_same_rows(db, "SELECT n, frequency_hz, damping_ratio, stable_orders, mpc, source"
				" FROM modes WHERE run_id = ? ORDER BY n", 1, 4) >= 10);
	assert_true(h_same_rows(db, "SELECT n, channel, magnitude, phase_deg FROM mode_shapes"
				" WHERE run_id = ? ORDER BY n, channel", 1, 4) >= 20);
}

/* The averaged radial spectrum of run equals the average of hits' stored records (harness.h). */
static void spectrum_is_average_of(long long run, const int *hits, int nhits)
{
	h_spectrum_is_average_of(db, conf, run, hits, nhits);
}

/* reply of one request, first line */
static char *ask(const char *cmd)
{
	char *out, *err;

	ctl(&out, &err, (char *[]){ (char *)cmd, NULL });
	if (out[0] == '\0') {	/* an error: the message is on stderr */
		free(out);
		return err;
	}
	free(err);
	return out;
}

/* Runs a and b have modes, and the same ones, bit for bit. */
static void same_modes(long long a, long long b)
{
	assert_true(a != b);
	assert_true(h_same_rows(db, "SELECT n, frequency_hz, damping_ratio, stable_orders, mpc, source"
				" FROM modes WHERE run_id = ? ORDER BY n", a, b) > 0);
	assert_true(h_same_rows(db, "SELECT n, channel, magnitude, phase_deg FROM mode_shapes"
				" WHERE run_id = ? ORDER BY n, channel", a, b) > 0);
}

/*
 * The technician overrides verdicts: rejects hit 1 (accepted by QC), tries
 * again (already rejected), accepts hit 3 (a double hit by QC); the session
 * reaches its target of 3 with hit 4. The stored run says which verdicts
 * were overridden, and its spectrum is the average of hits 2, 3 and 4 bit
 * for bit.
 */
static void test_overrides(void **state)
{
	char buf[2048], *r, *e;
	int w, status;

	(void)state;
	start_daemon();
	w = watcher();
	h_wait_line(w, "\"watching\":true", 5000);
	r = ask("accept-last");
	assert_non_null(strstr(r, "no session is running"));
	free(r);
	assert_int_equal(ctl(&r, &e, (char *[]){ "start", "--wheel", "W-O", "--averages", "3", NULL }), 0);
	free(r), free(e);
	r = ask("reject-last");
	assert_non_null(strstr(r, "no hit yet in this session"));
	free(r);
	h_wait_line(w, "\"event\":\"hit\",\"index\":1,", 20000);
	r = ask("reject-last");
	assert_string_equal(r, "{\"v\":1,\"ok\":true,\"index\":1,\"status\":\"rejected\"}\n");
	free(r);
	assert_string_equal(h_next_line(w, buf, sizeof(buf), 5000),
			    "{\"v\":1,\"event\":\"override\",\"index\":1,\"status\":\"rejected\","
			    "\"reason\":\"operator\",\"overrode\":\"accepted\",\"accepted\":0,"
			    "\"rejected\":1,\"target\":3}");
	r = ask("reject-last");
	assert_non_null(strstr(r, "hit 1 is already rejected (operator)"));
	free(r);
	h_wait_line(w, "\"index\":2,\"time_s\":2.00", 20000);
	h_wait_line(w, "\"index\":3,\"time_s\":3.50", 20000);
	r = ask("accept-last");
	assert_string_equal(r, "{\"v\":1,\"ok\":true,\"index\":3,\"status\":\"accepted\"}\n");
	free(r);
	assert_non_null(strstr(h_next_line(w, buf, sizeof(buf), 5000),
			       "\"event\":\"override\",\"index\":3,\"status\":\"accepted\",\"reason\":null,"
			       "\"overrode\":\"double_hit\",\"accepted\":2,\"rejected\":1"));
	r = ask("status");
	assert_non_null(strstr(r, "2/3 accepted, 1 rejected\nlast hit at 3.5"));
	assert_non_null(strstr(r, " s: accepted\n"));
	free(r);
	h_wait_line(w, "\"index\":4,\"time_s\":5.00", 20000);
	h_wait_line(w, "\"event\":\"stored\"", 20000);
	close(w);
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;

	{
		long long run = count("SELECT max(id) FROM runs WHERE wheel = 'W-O'");
		char sql[512];
		static const int kept[] = { 2, 3, 4 };

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits WHERE run_id = %lld AND ("
			 "(idx = 1 AND status = 'rejected' AND reason = 'operator' AND overrode = 'accepted') OR"
			 "(idx = 2 AND status = 'accepted' AND overrode IS NULL) OR"
			 "(idx = 3 AND status = 'accepted' AND reason IS NULL AND overrode = 'double_hit') OR"
			 "(idx = 4 AND status = 'accepted' AND overrode IS NULL))", run);
		assert_int_equal(count(sql), 4);
		snprintf(sql, sizeof(sql), "SELECT accepted * 10 + rejected FROM runs WHERE id = %lld", run);
		assert_int_equal(count(sql), 31);
		spectrum_is_average_of(run, kept, 3);
		/* reprocessed with the same settings, the operator's verdicts stay */
		{
			char exe[512], id[24];
			char *argv[] = { exe, "--db", db, "reprocess", id, NULL };

			snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
			snprintf(id, sizeof(id), "%lld", run);
			assert_int_equal(h_run(argv, NULL, NULL), 0);
			assert_int_equal(h_same_rows(db, "SELECT idx, status, reason, overrode FROM hits"
						     " WHERE run_id = ? ORDER BY idx", run, run + 1), 4);
			assert_true(h_same_rows(db, "SELECT channel, quantity, frequency_hz, magnitude"
						" FROM spectrum_lines WHERE run_id = ?"
						" ORDER BY channel, quantity, frequency_hz", run, run + 1) > 30000);
			same_modes(run, run + 1);
		}
		/* analysts see the override in impacts and show */
		{
			char exe[512], id[24], o[600], *text;
			char *imp[] = { exe, "--db", db, "impacts", id, "--json", NULL };
			char *show[] = { exe, "--db", db, "show", id, NULL };

			snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
			snprintf(id, sizeof(id), "%lld", run);
			snprintf(o, sizeof(o), "%s/imp.out", dir);
			assert_int_equal(h_run(imp, o, NULL), 0);
			text = h_slurp(o);
			assert_non_null(strstr(text, "\"status\": \"rejected\", \"reason\": \"operator\","));
			assert_non_null(strstr(text, "\"overrode\": \"double_hit\"}"));
			assert_non_null(strstr(text, "\"overrode\": \"accepted\"}"));
			free(text);
			assert_int_equal(h_run(show, o, NULL), 0);
			text = h_slurp(o);
			assert_non_null(strstr(text, "rejected  operator    0."));
			assert_non_null(strstr(text, "  (the operator's; automatic: accepted)\n"));
			assert_non_null(strstr(text, "  (the operator's; automatic: double_hit)\n"));
			free(text);
		}
	}
}

/* The n numbers of the JSON array after key (a member name with its quote) in text, into x. */
static void json_array(const char *text, const char *key, double *x, int n)
{
	const char *p = strstr(text, key);

	assert_non_null(p);
	p = strchr(p, '[');
	assert_non_null(p);
	for (int i = 0; i < n; i++) {
		char *end;

		x[i] = strtod(p + 1, &end);
		assert_true(end > p + 1);
		p = end;
	}
	assert_int_equal(*p, ']');
}

/*
 * The screen's view of hit 3 (impactctl hit 3), against its stored record:
 * each of the 256 buckets of 128 frames holds that stretch's minimum and
 * maximum, on both channels, to the 5 digits printed.
 */
static void check_view(const char *view, long long run)
{
	static float rec[2 * 32768];
	static double lo[256], hi[256];
	char sql[256];
	struct recblob *rb;
	sqlite3 *d;
	sqlite3_stmt *q;

	assert_non_null(strstr(view, "\"ok\":true,\"index\":3,\"verdict\":\"accepted\","));
	assert_non_null(strstr(view, "\"block\":32768,"));
	assert_non_null(strstr(view, "\"points\":256,"));
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	snprintf(sql, sizeof(sql), "SELECT data FROM hit_records WHERE run_id = %lld AND hit_idx = 3", run);
	assert_int_equal(sqlite3_prepare_v2(d, sql, -1, &q, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_step(q), SQLITE_ROW);
	assert_int_equal(recblob_create(&rb, 2, 32768, 51200), 0);
	assert_int_equal(recblob_decode(rb, sqlite3_column_blob(q, 0), (size_t)sqlite3_column_bytes(q, 0),
					rec), 0);
	recblob_destroy(rb);
	sqlite3_finalize(q);
	sqlite3_close(d);
	for (int ch = 0; ch < 2; ch++) {
		const char *at = strstr(view, ch ? "\"name\":\"axial\"" : "\"name\":\"radial\"");

		assert_non_null(at);
		json_array(at, "\"min\":", lo, 256);
		json_array(at, "\"max\":", hi, 256);
		for (int b = 0; b < 256; b++) {
			float mn = INFINITY, mx = -INFINITY;

			for (int k = b * 128; k < (b + 1) * 128; k++) {
				mn = fminf(mn, rec[ch * 32768 + k]);
				mx = fmaxf(mx, rec[ch * 32768 + k]);
			}
			if (fabs(lo[b] - mn) > 1e-4 * fabs(mn) + 1e-30 || fabs(hi[b] - mx) > 1e-4 * fabs(mx) + 1e-30)
				fail_msg("%s bucket %d: %g..%g shown, %g..%g stored", ch ? "axial" : "radial", b,
					 lo[b], hi[b], mn, mx);
		}
	}
}

/*
 * The live level of a running session: the last second (100 buckets once a
 * second has passed) of both channels, each bucket's minimum below its
 * maximum, the peak the largest |x| of them and within full scale, and the
 * trigger as configured.
 */
static void check_level(const char *text)
{
	static double lo[100], hi[100];

	assert_non_null(strstr(text, "\"ok\":true,\"source\":\"session\",\"seconds\":1,\"points\":100,"));
	assert_non_null(strstr(text, "\"trigger\":{\"channel\":\"radial\","));
	for (int ch = 0; ch < 2; ch++) {
		const char *at = strstr(text, ch ? "{\"name\":\"axial\"" : "{\"name\":\"radial\"");
		double peak = 0, top, fraction;

		assert_non_null(at);
		json_array(at, "\"min\":", lo, 100);
		json_array(at, "\"max\":", hi, 100);
		for (int b = 0; b < 100; b++) {
			assert_true(lo[b] <= hi[b]);
			peak = fmax(peak, fmax(fabs(lo[b]), fabs(hi[b])));
		}
		top = strtod(strstr(at, "\"peak\":") + 7, NULL);
		fraction = strtod(strstr(at, "\"peak_fraction\":") + 16, NULL);
		assert_true(fabs(top - peak) <= 1e-4 * peak);	/* 5 digits printed */
		assert_true(top > 0 && fraction > 0 && fraction <= 1);
	}
}

/*
 * Any hit by its index, while later hits come: hit 2 (accepted by QC)
 * rejected and hit 3 (a double hit) accepted once hit 4 is in; the
 * replies, the events and the refusals; the stored spectrum is the average
 * of the records the verdicts select, bit for bit; hit 3 as a screen
 * shows it (impactctl hit 3) against its stored record.
 */
static void test_overrides_by_index(void **state)
{
	char buf[2048], *r, *e, *view;
	int w, status, accepted[64], n = 0;

	(void)state;
	start_daemon();
	w = watcher();
	h_wait_line(w, "\"watching\":true", 5000);
	assert_int_equal(ctl(&r, &e, (char *[]){ "start", "--wheel", "W-I", NULL }), 0);
	free(r), free(e);
	h_wait_line(w, "\"index\":4,\"time_s\":5.00", 30000);
	assert_int_equal(ctl(&r, &e, (char *[]){ "reject", "2", NULL }), 0);
	assert_string_equal(r, "{\"v\":1,\"ok\":true,\"index\":2,\"status\":\"rejected\"}\n");
	free(r), free(e);
	assert_non_null(strstr(h_next_line(w, buf, sizeof(buf), 5000),
			       "\"event\":\"override\",\"index\":2,\"status\":\"rejected\","
			       "\"reason\":\"operator\",\"overrode\":\"accepted\""));
	assert_int_equal(ctl(&r, &e, (char *[]){ "accept", "3", NULL }), 0);
	assert_string_equal(r, "{\"v\":1,\"ok\":true,\"index\":3,\"status\":\"accepted\"}\n");
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "accept", "3", NULL }), 1);
	assert_non_null(strstr(e, "hit 3 is already accepted"));
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "reject", "99", NULL }), 1);
	assert_non_null(strstr(e, "no hit 99 in this session"));
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "reject", "two", NULL }), 2);
	assert_non_null(strstr(e, "reject: 'two' is not a hit's index"));
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "hit", "3", NULL }), 0);
	view = r;
	free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "hit", "99", NULL }), 1);
	assert_non_null(strstr(e, "no hit 99 in this session"));
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "level", NULL }), 0);
	check_level(r);
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "stop", NULL }), 0);
	free(r), free(e);
	h_wait_line(w, "\"event\":\"stored\"", 20000);
	close(w);
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;
	{
		long long run = count("SELECT max(id) FROM runs WHERE wheel = 'W-I'");
		char sql[512];

		snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits WHERE run_id = %lld AND ("
			 "(idx = 2 AND status = 'rejected' AND reason = 'operator' AND overrode = 'accepted') OR"
			 "(idx = 3 AND status = 'accepted' AND overrode = 'double_hit'))", run);
		assert_int_equal(count(sql), 2);
		for (int i = 1; i < 64; i++) {
			snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits WHERE run_id = %lld AND idx = %d"
				 " AND status = 'accepted'", run, i);
			if (count(sql) == 1)
				accepted[n++] = i;
		}
		assert_true(n >= 3 && accepted[0] == 1 && accepted[1] == 3);
		spectrum_is_average_of(run, accepted, n);
		/*
		 * The modes are fitted from the records the verdicts select (the
		 * session's sums, made as the hits came, include hit 2 and not 3):
		 * a reprocessing, which sums every accepted record again, fits the
		 * very same modes.
		 */
		{
			char exe[512], id[24];
			char *argv[] = { exe, "--db", db, "reprocess", id, NULL };

			snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
			snprintf(id, sizeof(id), "%lld", run);
			assert_int_equal(h_run(argv, NULL, NULL), 0);
			same_modes(run, count("SELECT max(id) FROM runs"));
		}
		check_view(view, run);
		free(view);
	}
}

/*
 * A session's own settings: a bad one is refused, naming it, and starts
 * nothing; good ones are the stored run's configuration (impactctl show
 * prints them), and the next session has the daemon's own again.
 */
/* t as the store writes a time: ISO 8601 UTC, into s [32]. */
static void utc(time_t t, char *s)
{
	struct tm tm;

	gmtime_r(&t, &tm);
	strftime(s, 32, "%Y-%m-%dT%H:%M:%SZ", &tm);
}

static void test_session_settings(void **state)
{
	char *r, *e, id[24], exe[512], o[600], *text;
	char *show[] = { exe, "--db", db, "show", id, NULL };
	int w, status;
	long long run;
	time_t t0, t1;

	(void)state;
	start_daemon();
	w = watcher();
	h_wait_line(w, "\"watching\":true", 5000);
	assert_int_equal(ctl(&r, &e, (char *[]){ "start", "--wheel", "W-SET", "--window", "hann", NULL }), 1);
	assert_non_null(strstr(e, "window: "));
	assert_non_null(strstr(e, "hann"));
	free(r), free(e);
	r = ask("status");
	assert_non_null(strstr(r, "idle"));
	free(r);
	/* a stop before any accepted hit stores nothing, and says so; --force stores it empty */
	assert_int_equal(ctl(&r, &e, (char *[]){ "start", "--wheel", "W-EMPTY", "--trigger-level",
						  "1e6", NULL }), 0);
	free(r), free(e);
	assert_int_equal(ctl(&r, &e, (char *[]){ "stop", NULL }), 1);
	if (!strstr(e, "stop: the session has no accepted hit: nothing is stored (stop --force"
		    " stores it empty; abort discards it)"))
		fail_msg("stop: %s", e);
	free(r), free(e);
	r = ask("status");
	assert_non_null(strstr(r, "armed"));	/* the session goes on */
	free(r);
	assert_int_equal(ctl(&r, &e, (char *[]){ "stop", "--force", NULL }), 0);
	assert_non_null(strstr(r, "\"run_id\":"));
	free(r), free(e);
	h_wait_line(w, "\"event\":\"stored\"", 20000);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE wheel = 'W-EMPTY' AND accepted = 0"), 1);

	t0 = time(NULL);
	assert_int_equal(ctl(&r, &e, (char *[]){ "start", "--wheel", "W-SET", "--window", "rect",
						  "--trigger-level", "30", "--pretrigger", "0.004", NULL }), 0);
	free(r), free(e);
	h_wait_line(w, "\"event\":\"hit\",\"index\":2,", 30000);	/* 2 s and more later */
	assert_int_equal(ctl(&r, &e, (char *[]){ "stop", NULL }), 0);
	free(r), free(e);
	h_wait_line(w, "\"event\":\"stored\"", 20000);
	t1 = time(NULL);
	close(w);
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;
	run = count("SELECT max(id) FROM runs WHERE wheel = 'W-SET'");
	assert_true(run > 0);
	assert_int_equal(count("SELECT count(*) FROM runs WHERE wheel = 'W-SET' AND config LIKE"
			       " '%window = rect%' AND config LIKE '%level = 30%'"
			       " AND config LIKE '%pretrigger = 0.004%'"), 1);
	assert_int_equal(count("SELECT window = 'rect' FROM runs WHERE wheel = 'W-SET'"), 1);
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(id, sizeof(id), "%lld", run);
	snprintf(o, sizeof(o), "%s/show.out", dir);
	assert_int_equal(h_run(show, o, NULL), 0);
	text = h_slurp(o);
	assert_non_null(strstr(text, "window = rect"));
	assert_non_null(strstr(text, "level = 30"));
	/* started when the session did, stored when it was: both shown */
	{
		char lo[32], hi[32], sql[300];

		utc(t0 - 1, lo), utc(t0 + 1, hi);
		snprintf(sql, sizeof(sql), "SELECT count(*) FROM runs WHERE id = %lld AND started_at BETWEEN"
			 " '%s' AND '%s'", run, lo, hi);
		assert_int_equal(count(sql), 1);
		utc(t1 - 2, lo), utc(t1 + 1, hi);
		snprintf(sql, sizeof(sql), "SELECT count(*) FROM runs WHERE id = %lld AND stored_at BETWEEN"
			 " '%s' AND '%s' AND stored_at > started_at", run, lo, hi);
		assert_int_equal(count(sql), 1);
		assert_non_null(strstr(text, "\n  started    "));
		assert_non_null(strstr(text, "\n  stored     "));
	}
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_start_checks_the_store),
		cmocka_unit_test(test_store_trouble_at_the_end),
		cmocka_unit_test(test_session_completes_like_replay),
		cmocka_unit_test(test_overrides),
		cmocka_unit_test(test_overrides_by_index),
		cmocka_unit_test(test_session_settings),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
