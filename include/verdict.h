/*
 * verdict.h - each hit's verdict, the hit list, and the averages that
 * follow from it.
 *
 * verdict judges a complete record (overload, double hit: qc.h), or takes
 * a verdict known beforehand (truncated, across a gap, an operator's),
 * keeps the run's hit list in stream order, and adds each accepted record
 * to the averaged spectra (spec.h) it owns. It also serves an operator's
 * override of the last verdict, in both directions, exactly: the sums
 * before the last accepted record are kept (spec_mark), and so is a copy
 * of the last complete record; an earlier hit's override computes the
 * averages again from the kept records (verdict_override_hit). It does no I/O, no logging and no locking:
 * it is pure, and one thread (the run's processing thread) calls it.
 *
 * Invariant: the averages hold exactly the records of the hits whose
 * verdict is VERDICT_ACCEPTED, in hit order; accepted + rejected equals
 * the number of hits.
 */
#ifndef IMPACTD_VERDICT_H
#define IMPACTD_VERDICT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "cfg.h"
#include "spec.h"

struct detect_hit;
struct verdict;

/* A hit's verdict: accepted, or the reason it was rejected. */
enum verdict_kind {
	VERDICT_NONE = -1,		/* no verdict (judge it; "overrode" nothing) */
	VERDICT_ACCEPTED = 0,
	VERDICT_DOUBLE_HIT,		/* a second impact inside the record */
	VERDICT_OVERLOAD,		/* a channel at 99 % of full scale, or a flat top */
	VERDICT_TRUNCATED,		/* the record runs past an end of the stream */
	VERDICT_NOT_USED,		/* accepted after the run had reached its target */
	VERDICT_DATA_GAP,		/* the record spans a gap in the stream */
	VERDICT_OPERATOR,		/* rejected by the operator */
	VERDICT_CONVERSION_CHANGED,	/* after the device came back with another conversion */
	VERDICT_COUNT
};

struct verdict_hit {
	int64_t frame;			/* trigger frame, from the stream's first frame */
	double time_s;			/* trigger time [s] */
	int64_t start;			/* first frame of its record */
	enum verdict_kind kind;		/* its verdict */
	enum verdict_kind overrode;	/* the automatic verdict an operator replaced, or NONE */
	double ratio;			/* double-hit ratio, NaN when not computed */
	double second_ms;		/* the second impact's delay [ms] (the best candidate,
					 * found or not), NaN when none was searched */
	double score;			/* the decision's statistic: a double hit above 1 (qc.h) */
	bool has_peak;			/* peak[] measured (the record was judged) */
	double peak[CFG_MAX_CHANNELS];	/* max |x| per channel, physical units */
	long record;			/* the caller's index of its kept record, or -1 */
};

struct verdict_params {
	struct spec_params spec;	/* the averaged spectra (spec.h); nch, nfft = block */
	int trig_ch;			/* the channel the double-hit test reads without force */
	double full_scale[CFG_MAX_CHANNELS];	/* per channel, physical units */
	const char *name[CFG_MAX_CHANNELS];	/* per channel, for messages (borrowed) */
	int target;			/* accepted hits wanted; 0 = every one */
	bool overrides;			/* keep what verdict_override needs */
};

/*
 * The parameters for a run of c (borrowed): its channels, block, window,
 * pretrigger, trigger channel, full scales and target; overrides as given.
 */
void verdict_params_init(struct verdict_params *p, const struct cfg *c, bool overrides);

/* Build the judge and its spectra. Returns 0, -EINVAL or -ENOMEM; *out untouched on error. */
int verdict_create(struct verdict **out, const struct verdict_params *p);
/* NULL is a no-op. */
void verdict_destroy(struct verdict *v);

/*
 * Give one detected hit its verdict: truncated when dh is; else fixed when
 * it is not VERDICT_NONE (VERDICT_ACCEPTED accepts without judging); else
 * judged from dh->data ([nch][block], borrowed). An acceptance past the
 * target becomes not_used. Accepted records enter the averages. overrode
 * and record are stored with the hit as given. Returns the hit's 1-based
 * index, or -ENOMEM when the list cannot grow (it doubles, rarely).
 */
int verdict_add(struct verdict *v, const struct detect_hit *dh, enum verdict_kind fixed,
		enum verdict_kind overrode, long record);

/*
 * The operator's verdict on the last hit: accept a rejected one (not a
 * truncated, data_gap or not_used record), or reject an accepted one (its
 * spectra are taken out exactly). Overriding an override restores the
 * automatic verdict. Needs params.overrides. Returns the hit's index, or a
 * negative errno with msg [size: len] saying why not.
 */
int verdict_override(struct verdict *v, bool accept, char *msg, size_t len);

/* A hit's kept record back (the caller's index, verdict_add's record) into rec [nch * block]. */
typedef int (*verdict_record_fn)(void *arg, long record, float *rec);
/*
 * The operator's verdict on any hit, by its 1-based index: as
 * verdict_override (which it is, for the last hit). For an earlier hit the
 * averages are computed again from the records of the hits then accepted,
 * in hit order, read back through get: exactly what those verdicts would
 * have given from the start. Needs every such record kept (-ENOTSUP
 * otherwise). Returns the index, or a negative errno with msg saying why.
 */
int verdict_override_hit(struct verdict *v, int idx, bool accept, verdict_record_fn get, void *arg,
			 char *msg, size_t len);

/* Hits so far. */
size_t verdict_get_count(const struct verdict *v);
/* Hit i (0-based, < verdict_get_count), valid until the next verdict_add. */
const struct verdict_hit *verdict_get_hit(const struct verdict *v, size_t i);
int verdict_get_accepted(const struct verdict *v);
int verdict_get_rejected(const struct verdict *v);
/* Has the run as many accepted hits as its target (a target of 0 never is)? */
bool verdict_at_target(const struct verdict *v);
/* The averaged spectra of the accepted hits (borrowed, owned by v). */
const struct spec *verdict_get_spec(const struct verdict *v);

/* The stored name of a verdict ("accepted", "double_hit", ...), or NULL for NONE. */
const char *verdict_name(enum verdict_kind k);
/* The verdict named s (a stored name), or VERDICT_NONE when s is NULL or unknown. */
enum verdict_kind verdict_parse(const char *s);

#endif
