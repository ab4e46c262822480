/*
 * store_int.h - what the two files of the store share, and nothing else
 * includes (SQLite's own sqliteInt.h pattern): the store object, its
 * prepared statements, and the one translation of SQLite's codes.
 *
 * store.c opens, migrates and writes; store_read.c reads; store_edit.c
 * deletes and annotates runs; store_modes.c
 * writes and reads the fitted modes; store_records.c writes and reads the
 * hits' records, and migrates float32 ones; store_import.c copies spill
 * files; store_rows.c reads and writes rows as they are.
 * They export only what include/store.h declares.
 */
#ifndef IMPACTD_STORE_INT_H
#define IMPACTD_STORE_INT_H

#include "store.h"

#include <sqlite3.h>
#include <stdbool.h>

/* Every statement the store prepares, once, in store_open. */
enum {
	Q_RUN_INS, Q_RUN_FIN, Q_CHAN_INS, Q_HIT_INS, Q_HITCH_INS, Q_SPEC_INS, Q_LINE_INS, Q_PEAK_INS,
	Q_PRED_INS, Q_REC_INS, Q_GAP_INS, Q_GAP_CNT,
	Q_MODE_INS, Q_SHAPE_INS, Q_MFIT_INS, Q_STAB_INS, Q_MODE_SEL, Q_SHAPE_SEL, Q_MFIT_SEL,
	Q_STAB_SEL,
	Q_RUN_ALL, Q_RUN_ONE, Q_RUN_CFG, Q_CHAN_SEL, Q_HIT_SEL, Q_PEAK_SEL, Q_PEAK_SEL_CH,
	Q_LINE_SEL, Q_LINE_HAS, Q_PRED_SEL, Q_SPEC_SEL, Q_REC_SEL, Q_COUNT
};

struct store {
	sqlite3 *db;
	char path[1024];
	enum store_mode mode;
	bool in_run;
	bool created;			/* this open made the file: removed again if no run lands */
	bool committed;			/* a run was committed through this handle */
	bool had_wal, had_shm;		/* -wal, -shm existed before this open */
	bool refused;			/* store_open failed on it */
	bool via_link;			/* path is a symbolic link */
	bool scratch;			/* store_scratch: a temporary copy */
	sqlite3_stmt *q[Q_COUNT];
	sqlite3_stmt *put[STORE_MAX_TABLES];	/* store_put_row's, by store_table.index */
};

/*
 * Log SQLite's message for what failed (naming the file) and return
 * SQLite's code rc as a negative errno.
 */
int store_int_fail(struct store *st, int rc, const char *what);
/* Step a write statement to completion, then reset it: 0 or store_int_fail's. */
int store_int_step_done(struct store *st, sqlite3_stmt *q, const char *what);
/* Bind v, or null when v is NaN. */
void store_int_bind_real(sqlite3_stmt *q, int i, double v);
/* Column i as text into dst [len] ("" for null). */
void store_int_text_col(sqlite3_stmt *q, int i, char *dst, size_t len);
/* Column i as a number, NaN for null. */
double store_int_real_col(sqlite3_stmt *q, int i);
/*
 * Add the SQL functions the migrations call (store_records.c) to st's
 * connection. 0 or store_int_fail's.
 */
int store_int_add_functions(struct store *st);
/* Finish a read loop: reset, and map the last step code (stop: the callback's, returned). */
int store_int_read_end(struct store *st, sqlite3_stmt *q, int rc, int stop);

#endif
