/*
 * bench_replay.h - make bench's replay figures: speed against a bare
 * decode, memory and bytes per hit, in the default configuration.
 */
#ifndef IMPACTD_BENCH_REPLAY_H
#define IMPACTD_BENCH_REPLAY_H

/* Print them for the files in dir (generated there when absent); 1 when every target is met. */
int bench_replay(const char *b, const char *dir);

#endif
