/*
 * A QEMU TCG plugin that counts the guest instructions executed between
 * two marker functions of a firmware image: from the first instruction of
 * `begin` (included) to the first instruction of `end` (excluded), for
 * every begin..end pair the run goes through.
 *
 *   qemu-system-arm ... -d plugin -D LOG \
 *     -plugin libinsn_count.so,begin=0xADDR,end=0xADDR[,hist=N]
 *
 * prints `insn_count #K: C insns` for each pair K and, with `hist=N`, the
 * instructions of pair N by address (`insn_hist 0xPC C`), which
 * crates/mcu/tools/qemu-insn/count.sh sums per function. These are
 * instructions, not cycles: QEMU models no pipeline.
 *
 * Written for this repository against QEMU's plugin API version 1 (QEMU
 * 7.2, Debian 12's qemu-system-arm). Debian 12 ships no qemu-plugin.h (no
 * package has it), and QEMU's own header is GPL-2.0-or-later, so this file
 * declares the few functions of the API it calls itself: their names and
 * signatures are QEMU's ABI, exported by the emulator and resolved when
 * it loads the plugin.
 *
 * SPDX-License-Identifier: MIT OR Apache-2.0
 */
#include <inttypes.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The part of QEMU's plugin API (version 1) this plugin uses. */
#define EXPORT __attribute__((visibility("default")))
typedef uint64_t plugin_id;
struct tb;
struct insn;
typedef struct {
    const char *target_name;
    struct { int min; int cur; } version;
    bool system_emulation;
    union { struct { int smp_vcpus; int max_vcpus; } system; };
} plugin_info;
enum cb_flags { CB_NO_REGS };
enum inline_op { INLINE_ADD_U64 };
void qemu_plugin_register_vcpu_tb_trans_cb(plugin_id, void (*)(plugin_id, struct tb *));
void qemu_plugin_register_vcpu_insn_exec_cb(struct insn *, void (*)(unsigned int, void *),
                                            enum cb_flags, void *);
void qemu_plugin_register_vcpu_insn_exec_inline(struct insn *, enum inline_op, void *, uint64_t);
size_t qemu_plugin_tb_n_insns(const struct tb *);
struct insn *qemu_plugin_tb_get_insn(const struct tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct insn *);
void qemu_plugin_register_atexit_cb(plugin_id, void (*)(plugin_id, void *), void *);
void qemu_plugin_outs(const char *);

EXPORT int qemu_plugin_version = 1;

/* One translated instruction: its address and how often it ran. The
 * blocks are never moved, so the inline counters may point into them. */
struct site { uint64_t pc, count, mark; };
#define BLOCK 4096
struct block { struct site s[BLOCK]; size_t n; struct block *next; };
static struct block *blocks, *last;

static uint64_t total, begin_pc, end_pc, at_begin;
static bool inside;
static unsigned pairs;
static long hist = -1;

static struct site *new_site(uint64_t pc)
{
    if (!last || last->n == BLOCK) {
        struct block *b = calloc(1, sizeof *b);
        if (!b) { fputs("insn_count: out of memory\n", stderr); exit(1); }
        if (last) last->next = b; else blocks = b;
        last = b;
    }
    struct site *s = &last->s[last->n++];
    s->pc = pc;
    return s;
}

/* Marks every counter at the start of the histogram's pair. */
static void snapshot(void)
{
    for (struct block *b = blocks; b; b = b->next)
        for (size_t i = 0; i < b->n; i++) b->s[i].mark = b->s[i].count;
}

static int by_pc(const void *a, const void *b)
{
    uint64_t x = ((const struct site *)a)->pc, y = ((const struct site *)b)->pc;
    return x < y ? -1 : x > y;
}

/* Prints the histogram's pair by address, one line per address. */
static void print_hist(void)
{
    size_t n = 0;
    for (struct block *b = blocks; b; b = b->next) n += b->n;
    struct site *all = malloc((n ? n : 1) * sizeof *all);
    if (!all) return;
    size_t k = 0;
    for (struct block *b = blocks; b; b = b->next)
        for (size_t i = 0; i < b->n; i++) {
            all[k] = b->s[i];
            all[k].count -= all[k].mark;
            k++;
        }
    qsort(all, n, sizeof *all, by_pc);
    char line[64];
    for (size_t i = 0; i < n;) {
        uint64_t pc = all[i].pc, c = 0;
        for (; i < n && all[i].pc == pc; i++) c += all[i].count;
        if (c) {
            snprintf(line, sizeof line, "insn_hist 0x%" PRIx64 " %" PRIu64 "\n", pc, c);
            qemu_plugin_outs(line);
        }
    }
    free(all);
}

static void on_begin(unsigned int vcpu, void *u)
{
    (void)vcpu; (void)u;
    at_begin = total;
    inside = true;
    if ((long)pairs == hist) snapshot();
}

static void on_end(unsigned int vcpu, void *u)
{
    (void)vcpu; (void)u;
    if (!inside) return;
    inside = false;
    if ((long)pairs == hist) print_hist();
    char line[64];
    snprintf(line, sizeof line, "insn_count #%u: %" PRIu64 " insns\n", pairs++, total - at_begin);
    qemu_plugin_outs(line);
}

static void on_translate(plugin_id id, struct tb *tb)
{
    (void)id;
    for (size_t i = 0, n = qemu_plugin_tb_n_insns(tb); i < n; i++) {
        struct insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        /* The marker callbacks run before the instruction is counted. */
        if (pc == begin_pc) qemu_plugin_register_vcpu_insn_exec_cb(insn, on_begin, CB_NO_REGS, NULL);
        if (pc == end_pc) qemu_plugin_register_vcpu_insn_exec_cb(insn, on_end, CB_NO_REGS, NULL);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, INLINE_ADD_U64, &total, 1);
        if (hist >= 0)
            qemu_plugin_register_vcpu_insn_exec_inline(insn, INLINE_ADD_U64, &new_site(pc)->count, 1);
    }
}

static void at_exit(plugin_id id, void *u)
{
    (void)id; (void)u;
    char line[80];
    snprintf(line, sizeof line, "insn_count: %" PRIu64 " insns in all, %u pairs\n", total, pairs);
    qemu_plugin_outs(line);
}

EXPORT int qemu_plugin_install(plugin_id id, const plugin_info *info, int argc, char **argv)
{
    (void)info;
    for (int i = 0; i < argc; i++) {
        if (!strncmp(argv[i], "begin=", 6)) begin_pc = strtoull(argv[i] + 6, NULL, 0) & ~1ull;
        else if (!strncmp(argv[i], "end=", 4)) end_pc = strtoull(argv[i] + 4, NULL, 0) & ~1ull;
        else if (!strncmp(argv[i], "hist=", 5)) hist = strtol(argv[i] + 5, NULL, 0);
        else { fprintf(stderr, "insn_count: unknown argument %s\n", argv[i]); return -1; }
    }
    if (!begin_pc || !end_pc) { fputs("insn_count: needs begin= and end=\n", stderr); return -1; }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
