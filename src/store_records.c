/*
 * store_records.c - the hits' raw records in the store (see store.h), and
 * the SQL function that migrates float32 records (schema version 9).
 *
 * Up to version 8 a record was one row per hit and channel, its samples
 * float32; version 9 keeps one blob per hit (recblob.h). The migration
 * runs inside SQL: impactd_pack_floats(position, samples), an aggregate
 * over one hit's rows, packs them into that blob as float32 channels, in
 * position order, so an old record reads back bit for bit.
 */
#include "store_int.h"
#include "log.h"
#include "recblob.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

int store_add_record(struct store *st, int64_t run, int hit, int64_t start_frame,
		     const void *blob, size_t len)
{
	sqlite3_stmt *q = st->q[Q_REC_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, hit);
	sqlite3_bind_int64(q, 3, start_frame);
	sqlite3_bind_blob64(q, 4, blob, len, SQLITE_STATIC);
	return store_int_step_done(st, q, "cannot store a hit record");
}

int store_get_record(struct store *st, int64_t run, int hit, int64_t *start_frame, void *buf,
		     size_t cap, size_t *len)
{
	sqlite3_stmt *q = st->q[Q_REC_SEL];
	int rc;

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, hit);
	rc = sqlite3_step(q);
	if (rc == SQLITE_ROW) {
		*len = (size_t)sqlite3_column_bytes(q, 1);
		if (*len > cap) {
			store_int_read_end(st, q, SQLITE_DONE, 0);
			log_err("%s: run %lld hit %d: a record of %zu bytes, more than the %zu its "
				"channels and block can take", st->path, (long long)run, hit, *len, cap);
			return -EPROTO;
		}
		*start_frame = sqlite3_column_int64(q, 0);
		if (*len)
			memcpy(buf, sqlite3_column_blob(q, 1), *len);
		return store_int_read_end(st, q, SQLITE_DONE, 0);
	}
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : -ENOENT;
}

/* ---- migration to version 9 --------------------------------------------- */

/* One hit's float32 rows, as the aggregate collects them. */
struct pack {
	int n;
	size_t bytes;			/* of each row's samples */
	int pos[RECBLOB_MAX_CHANNELS];
	void *row[RECBLOB_MAX_CHANNELS];
	const char *err;
};

static void pack_step(sqlite3_context *cx, int argc, sqlite3_value **argv)
{
	struct pack *p = sqlite3_aggregate_context(cx, sizeof(*p));
	int bytes = sqlite3_value_bytes(argv[1]);

	(void)argc;
	if (p == NULL) {
		sqlite3_result_error_nomem(cx);
		return;
	}
	if (p->err)
		return;
	if (p->n == RECBLOB_MAX_CHANNELS)
		p->err = "a hit with more than 16 channel records";
	else if (bytes % 4 || bytes == 0 || (p->n && (size_t)bytes != p->bytes))
		p->err = "a hit whose channel records differ in length";
	else if ((p->row[p->n] = sqlite3_malloc(bytes)) == NULL)
		p->err = "out of memory";
	if (p->err)
		return;
	memcpy(p->row[p->n], sqlite3_value_blob(argv[1]), (size_t)bytes);
	p->pos[p->n++] = sqlite3_value_int(argv[0]);
	p->bytes = (size_t)bytes;
}

static void pack_final(sqlite3_context *cx)
{
	struct pack *p = sqlite3_aggregate_context(cx, 0);
	const void *ch[RECBLOB_MAX_CHANNELS];
	uint8_t *out = NULL;

	if (p == NULL || (p->n == 0 && p->err == NULL)) {
		sqlite3_result_null(cx);
		return;
	}
	for (int i = 0; i < p->n && !p->err; i++) {	/* positions 0..n-1, each once */
		ch[i] = NULL;
		for (int k = 0; k < p->n; k++)
			if (p->pos[k] == i)
				ch[i] = p->row[k];
		if (ch[i] == NULL)
			p->err = "a hit whose channel records are not positions 0, 1, ...";
	}
	if (!p->err && (out = sqlite3_malloc64(RECBLOB_HEADER + (size_t)p->n *
					       (RECBLOB_ENTRY + p->bytes))) == NULL)
		p->err = "out of memory";
	if (p->err)
		sqlite3_result_error(cx, p->err, -1);
	else
		sqlite3_result_blob64(cx, out, recblob_pack_floats(ch, (size_t)p->n, p->bytes / 4, out),
				      sqlite3_free);
	for (int i = 0; i < p->n; i++)
		sqlite3_free(p->row[i]);
}

int store_int_add_functions(struct store *st)
{
	int rc = sqlite3_create_function_v2(st->db, "impactd_pack_floats", 2,
					    SQLITE_UTF8 | SQLITE_DETERMINISTIC, NULL, NULL, pack_step,
					    pack_final, NULL);

	return rc == SQLITE_OK ? 0 : store_int_fail(st, rc, "cannot add the migration's functions");
}
