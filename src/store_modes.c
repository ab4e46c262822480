/*
 * store_modes.c - a run's fitted modes, their fit and the stabilisation
 * chart: written inside the run's transaction, read back (see store.h).
 */
#include "store_int.h"

#include <errno.h>
#include <string.h>

int store_add_mode(struct store *st, int64_t run, const struct store_fit_mode *m)
{
	sqlite3_stmt *q = st->q[Q_MODE_INS];
	int rc;

	if (m->nshape > STORE_MODE_CHANNELS)
		return -EINVAL;
	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, m->n);
	sqlite3_bind_double(q, 3, m->frequency_hz);
	sqlite3_bind_double(q, 4, m->damping_ratio);
	sqlite3_bind_int(q, 5, m->stable_orders);
	store_int_bind_real(q, 6, m->mpc);
	sqlite3_bind_text(q, 7, m->source, -1, SQLITE_STATIC);
	if ((rc = store_int_step_done(st, q, "cannot store a mode")) < 0)
		return rc;
	q = st->q[Q_SHAPE_INS];
	for (size_t i = 0; i < m->nshape; i++) {
		sqlite3_bind_int64(q, 1, run);
		sqlite3_bind_int(q, 2, m->n);
		sqlite3_bind_text(q, 3, m->shape[i].channel, -1, SQLITE_STATIC);
		sqlite3_bind_double(q, 4, m->shape[i].magnitude);
		sqlite3_bind_double(q, 5, m->shape[i].phase_deg);
		if ((rc = store_int_step_done(st, q, "cannot store a mode's shape")) < 0)
			return rc;
	}
	return 0;
}

int store_add_mode_fit(struct store *st, int64_t run, const char *channel, double fit)
{
	sqlite3_stmt *q = st->q[Q_MFIT_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, channel, -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 3, fit);
	return store_int_step_done(st, q, "cannot store a mode fit");
}

int store_add_pole(struct store *st, int64_t run, const struct store_pole *p)
{
	sqlite3_stmt *q = st->q[Q_STAB_INS];

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, p->order);
	sqlite3_bind_double(q, 3, p->frequency_hz);
	sqlite3_bind_double(q, 4, p->damping_ratio);
	sqlite3_bind_text(q, 5, p->status, -1, SQLITE_STATIC);
	return store_int_step_done(st, q, "cannot store a stabilisation pole");
}

/* Mode m's shapes, from Q_SHAPE_SEL. */
static int read_shapes(struct store *st, int64_t run, struct store_fit_mode *m)
{
	sqlite3_stmt *q = st->q[Q_SHAPE_SEL];
	int rc;

	m->nshape = 0;
	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_int(q, 2, m->n);
	while ((rc = sqlite3_step(q)) == SQLITE_ROW && m->nshape < STORE_MODE_CHANNELS) {
		store_int_text_col(q, 0, m->shape[m->nshape].channel, sizeof(m->shape[0].channel));
		m->shape[m->nshape].magnitude = sqlite3_column_double(q, 1);
		m->shape[m->nshape].phase_deg = sqlite3_column_double(q, 2);
		m->nshape++;
	}
	if (rc == SQLITE_ROW)
		rc = SQLITE_DONE;	/* more channels than a mode holds: the first ones */
	return store_int_read_end(st, q, rc, 0);
}

int store_foreach_mode(struct store *st, int64_t run, store_mode_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_MODE_SEL];
	struct store_fit_mode m[1];
	int rc, stop = 0, err = 0;

	sqlite3_bind_int64(q, 1, run);
	while (!stop && !err && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		memset(m, 0, sizeof(m));
		m->n = sqlite3_column_int(q, 0);
		m->frequency_hz = sqlite3_column_double(q, 1);
		m->damping_ratio = sqlite3_column_double(q, 2);
		m->stable_orders = sqlite3_column_int(q, 3);
		m->mpc = store_int_real_col(q, 4);
		store_int_text_col(q, 5, m->source, sizeof(m->source));
		if ((err = read_shapes(st, run, m)) == 0)
			stop = cb(ctx, m);
	}
	if (err) {
		sqlite3_reset(q);
		sqlite3_clear_bindings(q);
		return err;
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_mode_fit(struct store *st, int64_t run, store_mode_fit_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_MFIT_SEL];
	char name[32];
	int rc, stop = 0;

	sqlite3_bind_int64(q, 1, run);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		store_int_text_col(q, 0, name, sizeof(name));
		stop = cb(ctx, name, sqlite3_column_double(q, 1));
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_pole(struct store *st, int64_t run, store_pole_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_STAB_SEL];
	struct store_pole p;
	int rc, stop = 0;

	sqlite3_bind_int64(q, 1, run);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		p.order = sqlite3_column_int(q, 0);
		p.frequency_hz = sqlite3_column_double(q, 1);
		p.damping_ratio = sqlite3_column_double(q, 2);
		store_int_text_col(q, 3, p.status, sizeof(p.status));
		stop = cb(ctx, &p);
	}
	return store_int_read_end(st, q, rc, stop);
}
