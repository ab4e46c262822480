/*
 * pgstore_copy.c - runs copied between a stand's store and the central
 * one (see pgstore.h).
 *
 * Push: each local run the central store lacks (by UUID) goes in one
 * transaction: its runs row (INSERT ... RETURNING the central id), every
 * other table of the run by COPY with run_id the central id, and the
 * spectra one by one for their central ids, their bins by COPY. A second
 * push finds every UUID there and copies nothing; a push killed midway
 * leaves its open transaction to the server, which rolls it back.
 *
 * Fetch: the rows of the runs of a scope, table by table in the local
 * schema's order, converted from libpq's text to the types the local
 * schema declares (floats exactly: PostgreSQL writes the shortest text
 * that reads back as the same double), under their central ids.
 */
#include "pgstore.h"

#if WITH_PQ
#include "pgstore_int.h"
#include "log.h"
#include "store.h"
#include "vec.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* A growing text buffer. */
struct buf {
	char *p;
	size_t n, cap;
};

static int put(struct buf *b, const char *s, size_t len)
{
	if (b->n + len + 1 > b->cap) {
		size_t cap = b->cap ? b->cap : 4096;
		char *p;

		while (cap < b->n + len + 1)
			cap *= 2;
		if ((p = realloc(b->p, cap)) == NULL)
			return -ENOMEM;
		b->p = p, b->cap = cap;
	}
	memcpy(b->p + b->n, s, len);
	b->n += len;
	b->p[b->n] = '\0';
	return 0;
}

static int putf(struct buf *b, const char *fmt, long long i, double d, int kind)
{
	char t[40];
	int n = kind ? snprintf(t, sizeof(t), fmt, d) : snprintf(t, sizeof(t), fmt, i);

	return put(b, t, (size_t)n);
}

/* A value in COPY's text format (copy) or as a text parameter (not copy: no escapes). */
static int put_value(struct buf *b, const struct store_value *v, bool copy)
{
	static const char hex[] = "0123456789abcdef";
	int rc = 0;

	switch (v->type) {
	case STORE_V_NULL: return put(b, "\\N", 2);
	case STORE_V_INT: return putf(b, "%lld", (long long)v->i, 0, 0);
	case STORE_V_REAL: return putf(b, "%.17g", 0, v->d, 1);
	case STORE_V_TEXT:
		for (size_t k = 0; rc == 0 && k < v->len; k++) {
			char c = ((const char *)v->p)[k];

			if (copy && (c == '\\' || c == '\t' || c == '\n' || c == '\r'))
				rc = put(b, c == '\\' ? "\\\\" : c == '\t' ? "\\t" : c == '\n' ? "\\n" : "\\r", 2);
			else
				rc = put(b, &c, 1);
		}
		return rc;
	case STORE_V_BLOB:
		rc = put(b, copy ? "\\\\x" : "\\x", copy ? 3 : 2);
		for (size_t k = 0; rc == 0 && k < v->len; k++) {
			unsigned char c = ((const unsigned char *)v->p)[k];
			char two[2] = { hex[c >> 4], hex[c & 15] };

			rc = put(b, two, 2);
		}
		return rc;
	}
	return -EINVAL;
}

/* ---- push ---------------------------------------------------------------- */

/* A local run: its id, its UUID, its parent; and its central id once known. */
struct lrun {
	int64_t id, parent, central;
	char uuid[40];
};

struct push {
	struct pgstore *p;
	struct store *st;
	const struct store_table *t;	/* [nt] */
	int nt;
	const char *stand;
	struct lrun *runs;
	size_t n, cap;
	const struct store_table *cur;	/* the table being copied */
	struct buf line;		/* a COPY row, or the parameters of an INSERT */
	int64_t key;			/* the central id the key column takes */
	int64_t got;			/* the central id the runs row got */
};

static int take_run(void *ctx, const struct store_value *v)
{
	struct push *ps = ctx;
	const struct store_table *t = &ps->t[0];
	struct lrun *r;

	if (vec_grow(&ps->runs, &ps->cap, ps->n, sizeof(*ps->runs), 64) < 0)
		return -ENOMEM;
	r = &ps->runs[ps->n++];
	memset(r, 0, sizeof(*r));
	for (int c = 0; c < t->ncols; c++) {
		if (strcmp(t->col[c], "id") == 0)
			r->id = v[c].i;
		else if (strcmp(t->col[c], "parent_run_id") == 0 && v[c].type == STORE_V_INT)
			r->parent = v[c].i;
		else if (strcmp(t->col[c], "uuid") == 0 && v[c].type == STORE_V_TEXT)
			snprintf(r->uuid, sizeof(r->uuid), "%s", (const char *)v[c].p);
	}
	return 0;
}

/* The central id of the local run id, 0 when it is not there (yet). */
static int64_t central_of(const struct push *ps, int64_t id)
{
	for (size_t i = 0; i < ps->n; i++)
		if (ps->runs[i].id == id)
			return ps->runs[i].central;
	return 0;
}

/* The central run of uuid: its id, 0 for none, or a negative errno. */
static int64_t find_uuid(struct pgstore *p, const char *uuid)
{
	const char *vals[1] = { uuid };
	PGresult *r = PQexecParams(p->conn, "SELECT id FROM runs WHERE uuid = $1", 1, NULL, vals, NULL,
				   NULL, 0);
	int64_t id = 0;
	int rc;

	if (r && PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1)
		id = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
	rc = pgstore_int_check(p, r, PGRES_TUPLES_OK, "look the run up");
	return rc < 0 ? rc : id;
}

/*
 * INSERT INTO t (every column but id) VALUES (...) RETURNING id, for the
 * row v, the key column set to ps->key (runs: the parent mapped, the
 * stand filled in). The new id, or a negative errno.
 */
static int64_t insert_returning(struct push *ps, const struct store_table *t, const struct store_value *v)
{
	const char *vals[STORE_MAX_COLUMNS];
	size_t off[STORE_MAX_COLUMNS];
	struct buf sql = { 0 };
	int n = 0, rc = 0;
	int64_t id = -EIO;
	PGresult *r;

	ps->line.n = 0;
	rc = put(&sql, "INSERT INTO ", 12) || put(&sql, t->name, strlen(t->name)) || put(&sql, " (", 2);
	for (int c = 0; rc == 0 && c < t->ncols; c++) {
		struct store_value x = v[c];

		if (strcmp(t->col[c], "id") == 0)
			continue;
		if (t->index == 0 && strcmp(t->col[c], "parent_run_id") == 0 && x.type == STORE_V_INT)
			x.i = central_of(ps, x.i), x.type = x.i ? STORE_V_INT : STORE_V_NULL;
		if (t->index == 0 && strcmp(t->col[c], "stand") == 0 && x.type == STORE_V_NULL && ps->stand[0])
			x = (struct store_value){ .type = STORE_V_TEXT, .p = ps->stand, .len = strlen(ps->stand) };
		if (t->index != 0 && c == t->key)
			x = (struct store_value){ .type = STORE_V_INT, .i = ps->key };
		rc = (n ? put(&sql, ", \"", 3) : put(&sql, "\"", 1)) || put(&sql, t->col[c], strlen(t->col[c])) ||
		     put(&sql, "\"", 1);
		off[n] = x.type == STORE_V_NULL ? SIZE_MAX : ps->line.n;
		rc = rc || (x.type != STORE_V_NULL && (put_value(&ps->line, &x, false) || put(&ps->line, "", 1)));
		if (x.type != STORE_V_NULL)
			ps->line.n++;	/* keep each parameter's NUL */
		n++;
	}
	rc = rc || put(&sql, ") VALUES (", 10);
	for (int i = 0; rc == 0 && i < n; i++) {
		char ph[16];

		rc = put(&sql, ph, (size_t)snprintf(ph, sizeof(ph), "%s$%d", i ? ", " : "", i + 1));
	}
	rc = rc || put(&sql, ") RETURNING id", 14);
	if (rc) {
		free(sql.p);
		return -ENOMEM;
	}
	for (int i = 0; i < n; i++)
		vals[i] = off[i] == SIZE_MAX ? NULL : ps->line.p + off[i];
	r = PQexecParams(ps->p->conn, sql.p, n, NULL, vals, NULL, NULL, 0);
	if (r && PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1)
		id = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
	rc = pgstore_int_check(ps->p, r, PGRES_TUPLES_OK, t->name);
	free(sql.p);
	return rc < 0 ? rc : id;
}

#define COPY_CHUNK (256 * 1024)	/* bytes of rows handed to libpq at a time */

/* The rows gathered in ps->line, to the server. 0 or -EIO. */
static int copy_flush(struct push *ps)
{
	if (ps->line.n > 0 && PQputCopyData(ps->p->conn, ps->line.p, (int)ps->line.n) != 1) {
		log_err("%s: COPY %s: %s", ps->p->shown, ps->cur->name, PQerrorMessage(ps->p->conn));
		return -EIO;
	}
	ps->line.n = 0;
	return 0;
}

/* One row of the table being COPYed (ps->cur), its key column ps->key: gathered, sent by the chunk. */
static int copy_row(void *ctx, const struct store_value *v)
{
	struct push *ps = ctx;
	const struct store_table *t = ps->cur;
	int rc = 0;

	for (int c = 0; rc == 0 && c < t->ncols; c++) {
		struct store_value x = c == t->key ? (struct store_value){ .type = STORE_V_INT, .i = ps->key } : v[c];

		rc = (c ? put(&ps->line, "\t", 1) : 0) || put_value(&ps->line, &x, true);
	}
	rc = rc || put(&ps->line, "\n", 1);
	if (rc)
		return -ENOMEM;
	return ps->line.n >= COPY_CHUNK ? copy_flush(ps) : 0;
}

/* COPY the rows of table t whose key is local into the central store, the key as central. */
static int copy_table(struct push *ps, const struct store_table *t, int64_t local, int64_t central)
{
	const struct store_table *saved = ps->cur;
	int64_t saved_key = ps->key;
	struct buf sql = { 0 };
	int rc, r2;

	rc = put(&sql, "COPY ", 5) || put(&sql, t->name, strlen(t->name)) || put(&sql, " (", 2);
	for (int c = 0; rc == 0 && c < t->ncols; c++)
		rc = put(&sql, c ? ", \"" : "\"", c ? 3 : 1) || put(&sql, t->col[c], strlen(t->col[c])) ||
		     put(&sql, "\"", 1);
	rc = rc || put(&sql, ") FROM STDIN", 12);
	if (rc) {
		free(sql.p);
		return -ENOMEM;
	}
	rc = pgstore_int_check(ps->p, PQexec(ps->p->conn, sql.p), PGRES_COPY_IN, t->name);
	free(sql.p);
	if (rc < 0)
		return rc;
	ps->cur = t;
	ps->key = central;
	ps->line.n = 0;
	rc = store_foreach_row(ps->st, t, false, local, copy_row, ps);
	if (rc == 0)
		rc = copy_flush(ps);
	ps->cur = saved;
	ps->key = saved_key;
	if (PQputCopyEnd(ps->p->conn, rc < 0 ? "the local store failed" : NULL) != 1)
		return -EIO;
	r2 = pgstore_int_check(ps->p, PQgetResult(ps->p->conn), PGRES_COMMAND_OK, t->name);
	while (PQgetResult(ps->p->conn) != NULL)
		;
	return rc < 0 ? rc : r2;
}

/* The runs row: inserted, its central id kept in ps->got. */
static int insert_run(void *ctx, const struct store_value *v)
{
	struct push *ps = ctx;

	ps->got = insert_returning(ps, ps->cur, v);
	return ps->got < 0 ? (int)ps->got : 0;
}

/* A spectrum of the run: inserted under the run's central id, then its bins under its own. */
static int insert_spectrum(void *ctx, const struct store_value *v)
{
	struct push *ps = ctx;
	const struct store_table *spectra = ps->cur;
	int64_t lid = 0, sid;

	for (int c = 0; c < spectra->ncols; c++)
		if (strcmp(spectra->col[c], "id") == 0)
			lid = v[c].i;
	if ((sid = insert_returning(ps, spectra, v)) < 0)
		return (int)sid;
	return copy_table(ps, &ps->t[ps->nt - 1], lid, sid);
}

/* Local run lr, in one transaction; its central id into lr->central. */
static int push_run(struct push *ps, struct lrun *lr)
{
	int rc;

	if ((rc = pgstore_int_exec(ps->p, "BEGIN", "begin")) < 0)
		return rc;
	ps->cur = &ps->t[0];
	ps->got = 0;
	rc = store_foreach_row(ps->st, ps->cur, false, lr->id, insert_run, ps);
	for (int i = 1; rc == 0 && i < ps->nt - 1; i++) {
		if (strcmp(ps->t[i].name, "spectra") == 0) {
			ps->cur = &ps->t[i];
			ps->key = ps->got;
			rc = store_foreach_row(ps->st, ps->cur, false, lr->id, insert_spectrum, ps);
		} else {
			rc = copy_table(ps, &ps->t[i], lr->id, ps->got);
		}
	}
	if (rc == 0 && ps->got > 0)
		rc = pgstore_int_exec(ps->p, "COMMIT", "commit the run");
	if (rc < 0 || ps->got <= 0) {
		PQclear(PQexec(ps->p->conn, "ROLLBACK"));
		return rc < 0 ? rc : -EIO;
	}
	lr->central = ps->got;
	return 0;
}

int pgstore_push(struct pgstore *p, struct store *st, const char *stand, struct pgstore_push_result *res)
{
	static struct store_table t[STORE_MAX_TABLES];
	struct push ps = { .p = p, .st = st, .t = t, .stand = stand ? stand : "" };
	int rc;

	memset(res, 0, sizeof(*res));
	if ((rc = store_tables(st, t, STORE_MAX_TABLES)) < 0)
		return rc;
	ps.nt = rc;
	if ((rc = store_foreach_row(st, &t[0], true, 0, take_run, &ps)) < 0)
		goto out;
	for (size_t i = 0; i < ps.n; i++) {
		struct lrun *lr = &ps.runs[i];
		int64_t have;

		if (lr->uuid[0] == '\0') {
			log_warn("run %lld has no UUID: not pushed (open the store with this impactctl once)",
				 (long long)lr->id);
			continue;
		}
		if ((have = find_uuid(p, lr->uuid)) < 0) {
			rc = (int)have;
			goto out;
		}
		if (have > 0) {
			lr->central = have;
			res->present++;
			continue;
		}
		rc = push_run(&ps, lr);
		if (rc == -EEXIST) {	/* another push made it meanwhile */
			lr->central = find_uuid(p, lr->uuid);
			res->present++;
			continue;
		}
		if (rc < 0) {
			log_err("%s: run %lld (%s) not pushed; the runs before it are there", p->shown,
				(long long)lr->id, lr->uuid);
			goto out;
		}
		res->pushed++;
	}
	rc = 0;
out:
	free(ps.runs);
	free(ps.line.p);
	return rc;
}

/* ---- fetch --------------------------------------------------------------- */

/* libpq's text of a value, as the local column's declared type. */
static int from_text(const char *s, int len, enum store_vtype decl, struct store_value *v, struct buf *blob)
{
	memset(v, 0, sizeof(*v));
	v->type = decl;
	if (decl == STORE_V_INT) {
		v->i = strtoll(s, NULL, 10);
	} else if (decl == STORE_V_REAL) {
		v->d = strtod(s, NULL);
	} else if (decl == STORE_V_BLOB) {
		if (len < 2 || s[0] != '\\' || s[1] != 'x')
			return -EPROTO;
		blob->n = 0;
		for (int k = 2; k + 1 < len; k += 2) {
			char two[3] = { s[k], s[k + 1], 0 }, c = (char)strtol(two, NULL, 16);

			if (put(blob, &c, 1) < 0)
				return -ENOMEM;
		}
		v->p = blob->p ? blob->p : "";
		v->len = blob->n;
	} else {
		v->p = s;
		v->len = (size_t)len;
	}
	return 0;
}

/* The rows of t for the runs ids (a PostgreSQL array literal), of channel (NULL: all), into dst: how many, or <0. */
static int fetch_table(struct pgstore *p, const struct store_table *t, const char *ids,
		       const struct pgstore_scope *sc, struct store *dst)
{
	const char *channel = sc->channel;
	struct buf sql = { 0 }, blob = { 0 };
	const char *vals[2] = { ids, channel };
	PGresult *r;
	int rc, nparams = 1;

	rc = put(&sql, "SELECT ", 7);
	for (int c = 0; rc == 0 && c < t->ncols; c++) {
		if (t->index == 0 && sc->no_config && strcmp(t->col[c], "config") == 0) {
			rc = put(&sql, c ? ", ''" : "''", c ? 4 : 2);
			continue;
		}
		rc = put(&sql, c ? ", \"" : "\"", c ? 3 : 1) || put(&sql, t->col[c], strlen(t->col[c])) ||
		     put(&sql, "\"", 1);
	}
	rc = rc || put(&sql, " FROM ", 6) || put(&sql, t->name, strlen(t->name));
	if (strcmp(t->name, "spectrum_bins") == 0)
		rc = rc || put(&sql, " WHERE spectrum_id IN (SELECT id FROM spectra WHERE run_id = ANY($1::bigint[]))", 79);
	else if (t->index == 0)
		rc = rc || put(&sql, " WHERE id = ANY($1::bigint[]) ORDER BY id", 41);
	else
		rc = rc || put(&sql, " WHERE run_id = ANY($1::bigint[])", 33);
	for (int c = 0; channel && t->index > 0 && c < t->ncols; c++)
		if (strcmp(t->col[c], "channel") == 0) {
			rc = rc || put(&sql, " AND channel = $2", 17);
			nparams = 2;
		}
	if (t->index > 0 && strcmp(t->name, "spectrum_bins") != 0)	/* the local indexes grow at their end */
		rc = rc || put(&sql, " ORDER BY run_id", 16);
	if (rc) {
		free(sql.p);
		return -ENOMEM;
	}
	r = PQexecParams(p->conn, sql.p, nparams, NULL, vals, NULL, NULL, 0);
	free(sql.p);
	if (r == NULL || PQresultStatus(r) != PGRES_TUPLES_OK)
		return pgstore_int_check(p, r, PGRES_TUPLES_OK, t->name);
	for (int row = 0; rc == 0 && row < PQntuples(r); row++) {
		struct store_value v[STORE_MAX_COLUMNS];

		for (int c = 0; rc == 0 && c < t->ncols; c++) {
			if (PQgetisnull(r, row, c))
				v[c] = (struct store_value){ .type = STORE_V_NULL };
			else
				rc = from_text(PQgetvalue(r, row, c), PQgetlength(r, row, c), t->decl[c], &v[c], &blob);
		}
		rc = rc || store_put_row(dst, t, v);
	}
	rc = rc ? rc : PQntuples(r);
	PQclear(r);
	free(blob.p);
	return rc;
}

/* The central ids of scope, as an array literal in ids; how many. */
static int scope_ids(struct pgstore *p, const struct pgstore_scope *sc, struct buf *ids)
{
	const char *vals[1] = { sc->wheel };
	PGresult *r;
	int n = 0, rc = put(ids, "{", 1);

	if (sc->runs) {
		for (size_t i = 0; rc == 0 && i < sc->nruns; i++)
			rc = putf(ids, i ? ",%lld" : "%lld", (long long)sc->runs[i], 0, 0);
		return rc < 0 ? rc : put(ids, "}", 1) < 0 ? -ENOMEM : (int)sc->nruns;
	}
	r = sc->wheel ? PQexecParams(p->conn, "SELECT id FROM runs WHERE wheel = $1", 1, NULL, vals, NULL, NULL, 0)
		      : PQexec(p->conn, "SELECT id FROM runs");
	if (r == NULL || PQresultStatus(r) != PGRES_TUPLES_OK)
		return pgstore_int_check(p, r, PGRES_TUPLES_OK, "list the runs");
	for (n = 0; rc == 0 && n < PQntuples(r); n++)
		rc = (n ? put(ids, ",", 1) : 0) || put(ids, PQgetvalue(r, n, 0), (size_t)PQgetlength(r, n, 0));
	PQclear(r);
	return rc || put(ids, "}", 1) ? -ENOMEM : n;
}

int pgstore_fetch(struct pgstore *p, const struct pgstore_scope *scope, struct store *dst)
{
	static struct store_table t[STORE_MAX_TABLES];
	struct buf ids = { 0 };
	int nt, rc, copied = 0;

	if ((nt = store_tables(dst, t, STORE_MAX_TABLES)) < 0)
		return nt;
	if ((rc = scope_ids(p, scope, &ids)) < 0 || (rc = store_begin_copy(dst)) < 0) {
		free(ids.p);
		return rc;
	}
	for (int i = 0; rc >= 0 && i < nt; i++) {
		bool heavy = !strcmp(t[i].name, "spectrum_bins") || !strcmp(t[i].name, "hit_records") ||
			     !strcmp(t[i].name, "stability");

		bool named = false;

		for (const char *const *n = scope->tables; n && *n; n++)
			named = named || strcmp(*n, t[i].name) == 0;
		if ((i > 0 && !scope->details && !named) || (heavy && !scope->heavy && !named))
			continue;
		rc = fetch_table(p, &t[i], ids.p, scope, dst);
		if (i == 0)
			copied = rc;
	}
	free(ids.p);
	if (rc < 0) {
		store_end_copy(dst, false);
		return rc;
	}
	return (rc = store_end_copy(dst, true)) < 0 ? rc : copied;
}

#endif	/* WITH_PQ */
