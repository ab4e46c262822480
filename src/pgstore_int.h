/*
 * pgstore_int.h - what the files of pgstore share, and nothing else
 * includes: the handle, and libpq's results translated once.
 *
 * pgstore.c connects and keeps the schema; pgstore_copy.c copies runs
 * both ways.
 */
#ifndef IMPACTD_PGSTORE_INT_H
#define IMPACTD_PGSTORE_INT_H

#include "pgstore.h"

#include <libpq-fe.h>
#include <stdbool.h>

struct pgstore {
	PGconn *conn;
	char shown[512];	/* the URL for messages */
};

/*
 * r's outcome: 0 when its status is want, else the server's message
 * logged with what and the URL, -EIO (-EEXIST for a unique violation).
 * r is cleared either way.
 */
int pgstore_int_check(struct pgstore *p, PGresult *r, ExecStatusType want, const char *what);
/* Run sql (no parameters, no rows wanted): 0 or pgstore_int_check's. */
int pgstore_int_exec(struct pgstore *p, const char *sql, const char *what);

#endif
