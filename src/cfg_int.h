/*
 * cfg_int.h - what the two files of the configuration share, and nothing
 * else includes: cfg.c reads and writes it, cfg_check.c validates it.
 */
#ifndef IMPACTD_CFG_INT_H
#define IMPACTD_CFG_INT_H

#include "cfg.h"

/* The index of key name in section sec of the key table, or -1. */
int cfg_int_key_index(const char *sec, const char *name);
/* "FILE:LINE: [sec] key: msg" (the line the key was set on, when it was); returns -EINVAL. */
int cfg_int_fail_key(const struct cfg *c, const char *sec, const char *key, const char *msg);

#endif
