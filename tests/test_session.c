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

#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static const char *dir;
static char sock[256], conf[256], errlog[256], db[256];
static pid_t pid, wpid;

static int ctl(char **out, char **err, char *const args[])
{
	char exe[512], o[512], e[512];
	char *argv[16] = { exe, "--socket", sock };
	int n = 3, rc;

	for (; args[n - 3] && n < 15; n++)
		argv[n] = args[n - 3];
	argv[n] = NULL;
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(o, sizeof(o), "%s/ctl.out", dir);
	snprintf(e, sizeof(e), "%s/ctl.err", dir);
	rc = h_run(argv, o, e);
	*out = h_slurp(o);
	*err = h_slurp(e);
	return rc;
}

static int watcher(void)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	int fd = socket(AF_UNIX, SOCK_STREAM, 0);
	static const char req[] = "{\"v\":1,\"cmd\":\"watch\"}\n";

	memcpy(sa.sun_path, sock, strlen(sock) + 1);
	assert_int_equal(connect(fd, (struct sockaddr *)&sa, sizeof(sa)), 0);
	assert_int_equal(send(fd, req, sizeof(req) - 1, MSG_NOSIGNAL), (ssize_t)sizeof(req) - 1);
	return fd;
}

/* the next line from fd within timeout_ms, newline removed; "" on timeout */
static const char *next_line(int fd, char *buf, size_t len, int timeout_ms)
{
	size_t n = 0;

	while (n + 1 < len) {
		struct pollfd p = { .fd = fd, .events = POLLIN };

		if (poll(&p, 1, timeout_ms) <= 0 || recv(fd, buf + n, 1, 0) != 1)
			break;
		if (buf[n] == '\n') {
			buf[n] = '\0';
			return buf;
		}
		n++;
	}
	buf[0] = '\0';
	return buf;
}

/* skip lines until one contains needle (within timeout_ms each); fails otherwise */
static void wait_for(int fd, const char *needle, int timeout_ms)
{
	char buf[2048];

	for (;;) {
		const char *l = next_line(fd, buf, sizeof(buf), timeout_ms);

		if (l[0] == '\0')
			fail_msg("no line with '%s'", needle);
		if (strstr(l, needle))
			return;
	}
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
	fprintf(out, "\n[store]\ndb = %s\n", db);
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
	assert_string_equal(next_line(w, buf, sizeof(buf), 5000), "{\"v\":1,\"ok\":true,\"watching\":true}");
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
			const char *l = next_line(w, buf, sizeof(buf), 20000);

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
							    "last hit at 2.000019531 s: accepted\n");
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
	assert_string_equal(out, "idle; last stored run 1\nlast hit at 5.000019531 s: accepted\n");
	free(out), free(err);

	/* stop mid-session: stored, its id in the reply */
	assert_int_equal(ctl(&out, &err, (char *[]){ "start", "--wheel", "W-U", NULL }), 0);
	free(out), free(err);
	wait_for(w, "\"event\":\"hit\",\"index\":1,", 20000);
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
	wait_for(w, "{\"v\":1,\"event\":\"stored\",\"run_id\":2}", 5000);
	wait_for(w, "{\"v\":1,\"event\":\"discarded\"}", 5000);
	wait_for(w, "\"event\":\"hit\",\"index\":1,", 20000);
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;
	assert_true(WIFEXITED(status));
	assert_int_equal(WEXITSTATUS(status), 0);
	close(w);
	/* impactctl watch, for people: it ends with the daemon */
	{
		char o[600], *text;

		assert_int_equal(waitpid(wpid, &status, 0), wpid);
		wpid = 0;
		assert_true(WIFEXITED(status));
		assert_int_equal(WEXITSTATUS(status), 0);
		snprintf(o, sizeof(o), "%s/watch.out", dir);
		text = h_slurp(o);
		assert_true(strncmp(text, "watching ", 9) == 0);
		if (!strstr(text, "hit 1 at 0.500 s: accepted; 1/3 accepted [######..............]\n"
			    "hit 2 at 2.000 s: accepted; 2/3 accepted [#############.......]\n"
			    "hit 3 at 3.500 s: rejected (double_hit); 2/3 accepted [#############.......]\n"
			    "hit 4 at 5.000 s: accepted; 3/3 accepted [####################]\n"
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
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_session_completes_like_replay),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
