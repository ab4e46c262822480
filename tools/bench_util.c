/*
 * bench_util.c - what make bench's parts share (see bench_util.h).
 */
#include "bench_util.h"

#include <errno.h>
#include <fcntl.h>
#include <spawn.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

double now(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

double spawn_wait(char *const argv[], const char *err_path, struct rusage *ru)
{
	posix_spawn_file_actions_t fa;
	double t0 = now(), t;
	pid_t pid;
	int st;

	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
	if (err_path)
		posix_spawn_file_actions_addopen(&fa, 2, err_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) != 0) {
		fprintf(stderr, "bench: cannot run %s\n", argv[0]);
		exit(1);
	}
	posix_spawn_file_actions_destroy(&fa);
	while (wait4(pid, &st, 0, ru) < 0 && errno == EINTR)
		;
	t = now() - t0;
	if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) {
		fprintf(stderr, "bench: %s failed%s%s\n", argv[0], err_path ? ": see " : "",
			err_path ? err_path : "");
		exit(1);
	}
	return t;
}

double run(char *const argv[], long *rss_kib)
{
	struct rusage ru;
	double t = spawn_wait(argv, NULL, &ru);

	*rss_kib = ru.ru_maxrss;
	return t;
}

double run_cpu(char *const argv[], const char *err_path, double *cpu_s)
{
	struct rusage ru;
	double t = spawn_wait(argv, err_path, &ru);

	*cpu_s = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
		 (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
	return t;
}

void make_spec(const char *path, const char *out, double seconds, int nch, const char *format)
{
	static const double fm[] = { 392, 1150, 1262, 1805, 2180, 2317, 2922, 3394, 3691, 4662 };
	FILE *f = fopen(path, "w");
	int n = 0;

	if (f == NULL) {
		perror(path);
		exit(1);
	}
	fprintf(f, "[fixture]\noutput = %s\nformat = %s\nsample_rate = 51200\n"
		   "duration = %g\nrange_v = 5\nnoise_v = 0.0002\nseed = 5\n", out, format, seconds);
	for (int c = 0; c < nch; c++)
		fprintf(f, "[channel %s%.0d]\nindex = %d\nsensitivity_mv_g = 10\n",
			c % 2 ? "axial" : "radial", c / 2, c);
	for (int m = 0; m < 10; m++) {
		fprintf(f, "[mode m%d]\nfrequency = %g\ndamping = 0.003\n", m, fm[m]);
		for (int c = 0; c < nch; c++)
			fprintf(f, "%s%.0d = %g\n", c % 2 ? "axial" : "radial", c / 2,
				(m + c) % 2 ? 0.02 : 0.006);
	}
	for (double t = 1.0; t < seconds - 1.0; t += 2.0) {
		n++;
		fprintf(f, "[hit %d]\ntime = %g\nforce = %g\n", n, t, 1800.0 + 50.0 * (n % 8));
	}
	fclose(f);
}

void remove_db(const char *path)
{
	char side[1024];

	unlink(path);
	snprintf(side, sizeof(side), "%s-wal", path);
	unlink(side);
	snprintf(side, sizeof(side), "%s-shm", path);
	unlink(side);
}

long long sql_int(const char *path, const char *sql)
{
	sqlite3 *d;
	sqlite3_stmt *q;
	long long v = -1;

	if (sqlite3_open_v2(path, &d, SQLITE_OPEN_READONLY, NULL) == SQLITE_OK &&
	    sqlite3_prepare_v2(d, sql, -1, &q, NULL) == SQLITE_OK) {
		if (sqlite3_step(q) == SQLITE_ROW)
			v = sqlite3_column_int64(q, 0);
		sqlite3_finalize(q);
	}
	sqlite3_close(d);
	return v;
}

