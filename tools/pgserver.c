/*
 * pgserver.c - a PostgreSQL server of one's own (see pgserver.h).
 */
#include "pgserver.h"

#include <fcntl.h>
#include <limits.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define PG_BIN "/usr/lib/postgresql/15/bin"
#define PG_UID 65534	/* nobody */

extern char **environ;

/* argv as the server's user, output into dir/pg.log; the exit status, or -1. */
static int as_server(const char *dir, char *const *argv)
{
	char log[600], *cmd[32] = { "/usr/bin/setpriv", "--reuid=65534", "--regid=65534", "--clear-groups" };
	char *const *use = argv;
	posix_spawn_file_actions_t fa;
	int n = 4, st;
	pid_t pid;

	if (geteuid() == 0) {
		for (int i = 0; argv[i] && n < 31; i++)
			cmd[n++] = argv[i];
		cmd[n] = NULL;
		use = cmd;
	}
	snprintf(log, sizeof(log), "%s/pg.log", dir);
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 1, log, O_WRONLY | O_CREAT | O_APPEND, 0644);
	posix_spawn_file_actions_adddup2(&fa, 1, 2);
	n = posix_spawn(&pid, use[0], &fa, NULL, use, environ);
	posix_spawn_file_actions_destroy(&fa);
	if (n != 0 || waitpid(pid, &st, 0) != pid)
		return -1;
	return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

int pgserver_start(const char *rel, char *url, size_t len)
{
	char data[PATH_MAX + 16], sock[PATH_MAX + 16], dir[PATH_MAX];
	char *initdb[] = { PG_BIN "/initdb", "-D", data, "-U", "impactd", "--auth=trust", "-E", "UTF8",
			   "--no-sync", NULL };

	if (access(PG_BIN "/initdb", X_OK) != 0 || access(PG_BIN "/pg_ctl", X_OK) != 0)
		return -1;
	if (realpath(rel, dir) == NULL)	/* the server works in its data directory: absolute paths */
		return -2;
	snprintf(data, sizeof(data), "%s/pgdata", dir);
	snprintf(sock, sizeof(sock), "%s/pgsock", dir);
	mkdir(sock, 0755);
	if (geteuid() == 0) {	/* the server's user reaches and owns its directories */
		chmod(dir, 0711);
		mkdir(data, 0700);
		if (chown(data, PG_UID, PG_UID) != 0 || chown(sock, PG_UID, PG_UID) != 0)
			return -2;
	}
	if (as_server(dir, initdb) != 0 || pgserver_resume(dir) != 0)
		return -2;
	snprintf(url, len, "postgresql:///postgres?host=%s&port=5432&user=impactd", sock);
	return 0;
}

int pgserver_resume(const char *rel)
{
	char data[PATH_MAX + 16], opts[PATH_MAX + 80], dir[PATH_MAX];
	char *start[] = { PG_BIN "/pg_ctl", "-D", data, "-w", "-o", opts, "start", NULL };

	if (realpath(rel, dir) == NULL)
		return -2;
	snprintf(data, sizeof(data), "%s/pgdata", dir);
	snprintf(opts, sizeof(opts), "-k %s/pgsock -c listen_addresses= -p 5432 -c fsync=off", dir);
	return as_server(dir, start) == 0 ? 0 : -2;
}

void pgserver_stop(const char *dir)
{
	char data[600];
	char *stop[] = { PG_BIN "/pg_ctl", "-D", data, "-w", "-m", "fast", "stop", NULL };

	snprintf(data, sizeof(data), "%s/pgdata", dir);
	if (access(data, F_OK) == 0)
		as_server(dir, stop);
}
