/*
 * syncer.c - pushing the stored runs to the central store (see syncer.h).
 */
#include "syncer.h"
#include "mod.h"
#include "log.h"
#include "thread.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

#define SYNC_BACKOFF_MS 1000		/* the first retry after a failure, doubled after each */
#define SYNC_BACKOFF_MAX_MS 30000

struct syncer {
	char db[1024], url[1024], stand[64];
	char ctl[PATH_MAX];		/* impactctl, beside impactd or in ../bin */
	pthread_t thread;
	pthread_mutex_t mu;
	pthread_cond_t cv;
	bool kicked, stopping;		/* under mu */
	pid_t child;			/* the push under way, 0 for none (under mu) */
};

/* impactctl next to the running impactd (a build tree), or in ../bin (an install), into out. */
static int find_ctl(char *out, size_t len)
{
	char self[PATH_MAX - 32];

	if (mod_exe_dir(self, sizeof(self)) < 0)
		return -ENOENT;
	snprintf(out, len, "%s/impactctl", self);
	if (access(out, X_OK) == 0)
		return 0;
	snprintf(out, len, "%s/../bin/impactctl", self);
	return access(out, X_OK) == 0 ? 0 : -ENOENT;
}

/*
 * One push, by impactctl sync in a process of its own: libpq never enters
 * the daemon, and a hung or failing server cannot take it down. Its
 * errors go to the daemon's stderr, but on a retry (quiet). *pushed: the
 * runs it pushed. 0, or -EIO when it failed.
 */
static int push_once(struct syncer *s, bool quiet, int *pushed)
{
	char *argv[] = { s->ctl, "--db", s->db, "sync", "--to", s->url, "--stand", s->stand, NULL };
	posix_spawn_file_actions_t fa;
	char line[256] = "";
	int out[2], st, rc;
	pid_t pid;

	*pushed = 0;
	if (pipe2(out, O_CLOEXEC) < 0)
		return -errno;
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, out[1], STDOUT_FILENO);
	if (quiet)
		posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
	pthread_mutex_lock(&s->mu);
	rc = s->stopping ? ECANCELED : posix_spawn(&pid, s->ctl, &fa, NULL, argv, environ);
	if (rc == 0)
		s->child = pid;
	pthread_mutex_unlock(&s->mu);
	posix_spawn_file_actions_destroy(&fa);
	close(out[1]);
	if (rc != 0) {
		close(out[0]);
		return -rc;
	}
	{	/* its one line: "N runs pushed, M already there" */
		ssize_t n = read(out[0], line, sizeof(line) - 1);

		line[n > 0 ? n : 0] = '\0';
	}
	close(out[0]);
	while (waitpid(pid, &st, 0) < 0 && errno == EINTR)
		;
	pthread_mutex_lock(&s->mu);
	s->child = 0;
	pthread_mutex_unlock(&s->mu);
	*pushed = atoi(line);
	return WIFEXITED(st) && WEXITSTATUS(st) == 0 ? 0 : -EIO;
}

static void *loop(void *arg)
{
	struct syncer *s = arg;
	long backoff = 0;	/* ms; 0: no failure since the last push */
	bool down = false;

	pthread_mutex_lock(&s->mu);
	while (!s->stopping) {
		int rc, pushed;

		if (!s->kicked || backoff > 0) {
			struct timespec until;

			clock_gettime(CLOCK_REALTIME, &until);
			if (backoff > 0) {
				until.tv_sec += backoff / 1000;
				until.tv_nsec += (backoff % 1000) * 1000000L;
				if (until.tv_nsec >= 1000000000L)
					until.tv_sec++, until.tv_nsec -= 1000000000L;
				pthread_cond_timedwait(&s->cv, &s->mu, &until);
			} else {
				pthread_cond_wait(&s->cv, &s->mu);
			}
			if (s->stopping)
				break;
			if (!s->kicked && backoff == 0)
				continue;
		}
		s->kicked = false;
		pthread_mutex_unlock(&s->mu);
		rc = push_once(s, down, &pushed);
		pthread_mutex_lock(&s->mu);
		if (rc < 0) {
			if (!down)
				log_warn("sync: the central store cannot take the runs now; the local store has "
					 "them, and they go when it can (tried again from %d s on)",
					 SYNC_BACKOFF_MS / 1000);
			down = true;
			backoff = backoff ? backoff * 2 : SYNC_BACKOFF_MS;
			if (backoff > SYNC_BACKOFF_MAX_MS)
				backoff = SYNC_BACKOFF_MAX_MS;
			continue;
		}
		if (down || pushed)
			log_info("sync: %d run%s pushed to the central store%s", pushed,
				 pushed == 1 ? "" : "s", down ? " (reached again)" : "");
		down = false;
		backoff = 0;
	}
	pthread_mutex_unlock(&s->mu);
	return NULL;
}

int syncer_create(struct syncer **out, const char *db, const char *url, const char *stand)
{
	struct syncer *s = calloc(1, sizeof(*s));
	int rc;

	if (s == NULL)
		return -ENOMEM;
	snprintf(s->db, sizeof(s->db), "%s", db);
	snprintf(s->url, sizeof(s->url), "%s", url);
	snprintf(s->stand, sizeof(s->stand), "%s", stand ? stand : "");
	if ((rc = find_ctl(s->ctl, sizeof(s->ctl))) < 0) {
		log_err("sync: no impactctl beside impactd or in ../bin: the runs are not pushed");
		free(s);
		return rc;
	}
	pthread_mutex_init(&s->mu, NULL);
	pthread_cond_init(&s->cv, NULL);
	s->kicked = true;	/* what is stored already goes first */
	if ((rc = thread_start(&s->thread, loop, s)) < 0) {
		pthread_cond_destroy(&s->cv);
		pthread_mutex_destroy(&s->mu);
		free(s);
		return rc;
	}
	*out = s;
	return 0;
}

void syncer_kick(struct syncer *s)
{
	if (s == NULL)
		return;
	pthread_mutex_lock(&s->mu);
	s->kicked = true;
	pthread_cond_signal(&s->cv);
	pthread_mutex_unlock(&s->mu);
}

void syncer_destroy(struct syncer *s)
{
	if (s == NULL)
		return;
	pthread_mutex_lock(&s->mu);
	s->stopping = true;
	if (s->child > 0)
		kill(s->child, SIGTERM);	/* a push cut short leaves nothing half there */
	pthread_cond_signal(&s->cv);
	pthread_mutex_unlock(&s->mu);
	pthread_join(s->thread, NULL);
	pthread_cond_destroy(&s->cv);
	pthread_mutex_destroy(&s->mu);
	free(s);
}
