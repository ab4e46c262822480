/*
 * persist.c - a measured session kept, whatever the store does (see persist.h).
 */
#include "persist.h"
#include "log.h"
#include "run.h"
#include "store.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* One store of r into the database at path. 0 or a negative errno (logged by the store). */
static int store_into(struct run *r, const char *path)
{
	struct store *st = NULL;
	int rc = store_open(&st, path, STORE_RW);

	if (rc == 0)
		rc = run_store(r, st);
	store_close(st);
	return rc;
}

/* Sleep ms, in steps, cut short when hurry is set. */
static void backoff(int ms, atomic_int *hurry)
{
	struct timespec step = { 0, 100 * 1000000L };

	for (int t = 0; t < ms && !(hurry && atomic_load(hurry)); t += 100)
		nanosleep(&step, NULL);
}

/* Spill r into a database of its own in record_dir. 0 or a negative errno (logged). */
static int spill(struct run *r, const struct cfg *c, const char *wheel, struct persist_result *res)
{
	int rc;

	if (mkdir(c->daemon.record_dir, 0750) != 0 && errno != EEXIST) {
		rc = -errno;
		log_err("%s: cannot spill the session there: %s", c->daemon.record_dir, strerror(-rc));
		return rc;
	}
	if ((rc = persist_path(c, wheel, ".spill.db", res->spilled, sizeof(res->spilled))) < 0) {
		log_err("%s: no room for a spill file's name", c->daemon.record_dir);
		res->spilled[0] = '\0';
		return rc;
	}
	if ((rc = store_into(r, res->spilled)) < 0) {
		res->spilled[0] = '\0';
		return rc;
	}
	return 0;
}

int persist_run(struct run *r, const struct cfg *c, const char *wheel, atomic_int *hurry,
		struct persist_result *res)
{
	static const int wait_ms[PERSIST_TRIES - 1] = { 1000, 2000, 4000 };
	struct run_result rr;
	int rc;

	memset(res, 0, sizeof(*res));
	for (;;) {
		res->tries++;
		if ((rc = store_into(r, c->store.db)) == 0) {
			run_get_result(r, &rr);
			res->run_id = rr.run_id;
			return 0;
		}
		res->store_rc = rc;
		log_warn("session for wheel %s: %s did not take it (%s), try %d of %d", wheel,
			 c->store.db, strerror(-rc), res->tries, PERSIST_TRIES);
		if (res->tries == PERSIST_TRIES || (hurry && atomic_load(hurry)))
			break;
		backoff(wait_ms[res->tries - 1], hurry);
	}
	if ((rc = spill(r, c, wheel, res)) < 0) {
		log_err("session for wheel %s: neither the store nor a spill file could take it: "
			"the measurement is lost", wheel);
		return rc;
	}
	run_get_result(r, &rr);
	res->run_id = rr.run_id;
	log_warn("session for wheel %s kept in %s (run %lld there): the store did not take it (%s); "
		 "impactctl --db %s reads it, impactctl import %s copies it into the store", wheel,
		 res->spilled, (long long)res->run_id, strerror(-res->store_rc), res->spilled, res->spilled);
	return 1;
}

int persist_path(const struct cfg *c, const char *wheel, const char *suffix, char *out, size_t len)
{
	char stamp[32], safe[64];
	time_t now = time(NULL);
	struct tm tm;
	size_t n = 0;

	if (out == NULL || len == 0)
		return -EINVAL;
	gmtime_r(&now, &tm);
	strftime(stamp, sizeof(stamp), "%Y%m%dT%H%M%SZ", &tm);
	for (const char *p = wheel; *p && n + 1 < sizeof(safe); p++)
		safe[n++] = (isalnum((unsigned char)*p) || strchr("._-", *p)) ? *p : '_';
	safe[n] = '\0';
	for (int i = 1; i < 1000; i++) {
		char count[8] = "";
		int w;

		if (i > 1)
			snprintf(count, sizeof(count), "-%d", i);
		w = snprintf(out, len, "%s/%s%s%s%s%s", c->daemon.record_dir, stamp, n ? "-" : "",
			     safe, count, suffix);
		if (w < 0 || (size_t)w >= len)
			return -ENAMETOOLONG;
		if (access(out, F_OK) != 0)
			return 0;
	}
	return -EEXIST;
}

