/*
 * reprocess.h - analyse a stored run's records again, as a new run.
 *
 * reprocess reads the raw record of every hit a run kept ([store]
 * keep_records), judges and averages them again with a configuration
 * (the run's own, with overrides), and stores the result as a new run
 * linked to its parent. Truncated hits stay truncated, a record across a
 * gap stays data_gap, and an operator's verdicts are kept. It touches no
 * driver and no stream: it needs only the store (verdict.h, run_save.h).
 *
 * Invariant: with the parent's own configuration the new run's verdicts,
 * spectra and peaks equal the parent's bit for bit.
 */
#ifndef IMPACTD_REPROCESS_H
#define IMPACTD_REPROCESS_H

#include <stdint.h>

struct cfg;
struct store;

/*
 * Reprocess run parent of st (open read-write, borrowed) with cfg; what
 * the records were cut with (rate, range, block, pretrigger, channels)
 * must be as in parent_cfg, the parent's own. Returns 0 with *run_id set
 * to the new run, -EINVAL (logged) for a change the records cannot take,
 * -ENOENT (logged) without the run or its records, or another negative
 * errno with nothing stored.
 */
int reprocess_run(struct store *st, int64_t parent, const struct cfg *cfg,
		  const struct cfg *parent_cfg, int64_t *run_id);

#endif
