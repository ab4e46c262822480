/*
 * persist.h - a measured session kept, whatever the store does.
 *
 * When a daemon session's stream has ended, persist stores its run (run.h)
 * into [store] db. When the store will not take it (locked past SQLite's
 * busy timeout, a newer schema, read-only, full), it tries again with a
 * backoff of 1, 2 and 4 s; after the last try, or at once after a failure
 * once the daemon is stopping, it spills the run into a database of its
 * own in [daemon] record_dir (UTC-WHEEL.spill.db), which every impactctl
 * command reads as it reads the store, and `impactctl import` copies into
 * the store later (store_import). A measured session is dropped only
 * when neither can be written, and that is said loudly. It also names a
 * session's files (persist_path). It runs on the session's thread, never
 * on the daemon's loop, so no client waits on the store.
 */
#ifndef IMPACTD_PERSIST_H
#define IMPACTD_PERSIST_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "cfg.h"

#define PERSIST_TRIES 4			/* stores tried before the run is spilled */

struct run;

/* How a session's run was kept. */
struct persist_result {
	int tries;			/* stores tried */
	int store_rc;			/* the last store's error, 0 when stored */
	int64_t run_id;			/* in the store, or in the spill file */
	char spilled[CFG_PATH_MAX];	/* the spill file, "" when stored (or lost) */
};

/*
 * Keep r (its run_execute returned 0) for wheel, as c says. hurry (may be
 * NULL): once set, a failed store spills at once. Returns 0 when stored, 1
 * when spilled, or a negative errno when neither worked (logged). res:
 * output. Called on the session's thread.
 */
int persist_run(struct run *r, const struct cfg *c, const char *wheel, atomic_int *hurry,
		struct persist_result *res);

/*
 * A new file's name for a session on wheel: record_dir/UTC-WHEEL<suffix>,
 * the wheel id kept to [A-Za-z0-9._-], a counter added if the name is
 * taken, into out [size: len]. 0, -ENAMETOOLONG or -EEXIST.
 */
int persist_path(const struct cfg *c, const char *wheel, const char *suffix, char *out, size_t len);

#endif
