/*
 * pgstore.h - a workshop's central store in PostgreSQL, through libpq.
 *
 * It holds the tables and views of the SQLite store (store.h), made from
 * the same migrations (schema.h) turned into PostgreSQL's types, with the
 * runs of every stand keyed by their UUID: a run's id there is the central
 * store's own. pgstore_push copies the runs a stand's store holds and the
 * central one lacks, each in one transaction, so that it can be repeated
 * and resumed at will: a run is there whole, once, or not at all.
 * pgstore_fetch copies central runs into a SQLite store under their
 * central ids, so that every read command runs on them unchanged and
 * prints what it prints for a stand.
 *
 * It does not analyse, and it never takes credentials: libpq finds them
 * in its usual places (PGPASSFILE, ~/.pgpass, a service file); a URL with
 * a password is refused. Built with WITH_PQ=0, opening says so.
 *
 * Threads: a handle belongs to one thread at a time.
 */
#ifndef IMPACTD_PGSTORE_H
#define IMPACTD_PGSTORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct pgstore;
struct store;

/* Whether s names a PostgreSQL database (postgresql:// or postgres://). */
bool pgstore_is_url(const char *s);
/*
 * Whether url can name a central store: a PostgreSQL URL without a
 * password. 0, or -EINVAL with why [len] saying what is wrong (not logged).
 */
int pgstore_check_url(const char *url, char *why, size_t len);

/*
 * Connect to url and bring its schema to this program's version (made on
 * first use). Returns 0, or a negative errno (logged, the URL shown without
 * secrets): -EINVAL a URL with a password, -ENOTCONN the server cannot be
 * reached or refused us, -EPROTO a newer schema, -ENOTSUP not compiled in.
 */
int pgstore_open(struct pgstore **out, const char *url);
/* NULL is a no-op. */
void pgstore_close(struct pgstore *p);

/* What pgstore_push did. */
struct pgstore_push_result {
	int pushed;		/* runs copied */
	int present;		/* runs the central store already had */
};

/*
 * Copy every run of st (read) that the central store lacks, oldest first,
 * each in one transaction: its row (stand: the run's, else `stand`; the
 * parent: the central id of the parent run, when that one is there) and
 * every row of every table of the run. Stops at the first failure: what
 * was committed stays, and a later push goes on from there. Returns 0 or a
 * negative errno (logged).
 */
int pgstore_push(struct pgstore *p, struct store *st, const char *stand, struct pgstore_push_result *res);

/* Which central runs, and how much of each, pgstore_fetch copies. */
struct pgstore_scope {
	const int64_t *runs;	/* these central run ids [nruns] ... */
	size_t nruns;
	const char *wheel;	/* ... or every run of this wheel (NULL: ...) */
	bool all;		/* ... or every run */
	bool details;		/* every table of the runs, not only the runs rows ... */
	const char *const *tables;	/* ... or these tables besides (NULL-terminated; NULL: none) */
	const char *channel;	/* of a table with a channel column, only this channel's rows (NULL: all) */
	bool no_config;		/* the runs without their configuration snapshot (copied as "") */
	bool heavy;		/* the spectra's bins, the records and the stability charts too */
};

/*
 * Copy the runs of scope, under their central ids, into dst (a new, empty
 * store opened read-write), in one transaction. A run id of scope that the
 * central store lacks is simply not copied. Returns the number of runs
 * copied, or a negative errno (logged).
 */
int pgstore_fetch(struct pgstore *p, const struct pgstore_scope *scope, struct store *dst);

#endif
