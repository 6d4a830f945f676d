/*
 * A perception process in C for `basepush-sim --no-object-state`: it reads the
 * simulator's truth, adds seeded noise and publishes the box's ObjectState through
 * the basepush C API, one sample per new truth (lockstep: stamped with the truth's
 * stamp, the daemon's clock there) or at --rate Hz stamped with CLOCK_MONOTONIC now
 * (realtime). Replace the truth by your detector's output and keep the rest.
 *
 *   cc -O2 -I capi/include capi/examples/sim_perception.c -L target/debug \
 *      -lbasepush_capi -lm -o sim_perception
 *   ./sim_perception PREFIX [lockstep|realtime] [--bad KIND@N]... [--rate HZ]
 *
 * --bad KIND@N replaces the N-th sample by a bad one (nan, inf, range, stale,
 * future), as the Python example does. Prints "ready" on stderr once subscribed to
 * the truth. Waits for the first truth; exits 0 after 3 s without truth once it
 * has seen some (the simulator ended), 2 on a usage error, 1 when the API fails.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <signal.h>

#include "basepush.h"

#define MAX_BAD 32

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

/* xorshift64* and Box-Muller: seeded, portable noise. */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double uniform01(void) {
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return ((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static double gauss(double sigma) {
    double u = uniform01(), v = uniform01();
    if (u < 1e-300) u = 1e-300;
    return sigma * sqrt(-2.0 * log(u)) * cos(2.0 * M_PI * v);
}

static void sleep_us(long us) {
    struct timespec ts = {us / 1000000, (us % 1000000) * 1000};
    nanosleep(&ts, NULL);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s PREFIX [lockstep|realtime] [--bad KIND@N]... [--rate HZ]\n", argv[0]);
        return 2;
    }
    const char *prefix = argv[1];
    int lockstep = 1;
    double rate = 30.0;
    struct { long n; char kind[8]; } bad[MAX_BAD];
    int n_bad_rules = 0;
    for (int i = 2; i < argc; i++) {
        if (strcmp(argv[i], "lockstep") == 0) lockstep = 1;
        else if (strcmp(argv[i], "realtime") == 0) lockstep = 0;
        else if (strcmp(argv[i], "--rate") == 0 && i + 1 < argc) {
            rate = atof(argv[++i]);
            if (!(rate >= 0.1 && rate <= 1000.0)) { fprintf(stderr, "--rate %g: not in [0.1, 1000]\n", rate); return 2; }
        } else if (strcmp(argv[i], "--bad") == 0 && i + 1 < argc && n_bad_rules < MAX_BAD) {
            const char *arg = argv[++i];
            const char *at = strchr(arg, '@');
            size_t len = at ? (size_t)(at - arg) : 0;
            if (!at || len == 0 || len >= sizeof bad[0].kind || atol(at + 1) < 1) {
                fprintf(stderr, "--bad %s: expected KIND@N\n", arg);
                return 2;
            }
            memcpy(bad[n_bad_rules].kind, arg, len);
            bad[n_bad_rules].kind[len] = 0;
            bad[n_bad_rules].n = atol(at + 1);
            n_bad_rules++;
        } else {
            fprintf(stderr, "unknown argument %s\n", argv[i]);
            return 2;
        }
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);

    bp_client *client = NULL;
    bp_status st = bp_open(prefix, NULL, &client);
    if (st != BP_OK) {
        fprintf(stderr, "bp_open: %s\n", bp_status_str(st));
        return 1;
    }
    bp_sim_truth truth, latest;
    memset(&truth, 0, sizeof truth);
    memset(&latest, 0, sizeof latest);
    int have_truth = 0;
    /* The first read subscribes to the truth (a sample already there counts). */
    st = bp_read_truth(client, &truth);
    if (st != BP_OK && st != BP_NO_DATA) {
        fprintf(stderr, "bp_read_truth: %s\n", bp_status_str(st));
        bp_close(client);
        return 1;
    }
    int first_fresh = (st == BP_OK);
    if (first_fresh) { latest = truth; have_truth = 1; }
    fprintf(stderr, "ready\n");
    long published = 0, n_bad = 0;
    uint64_t last_truth_ns = bp_monotonic_ns();
    uint64_t period_ns = (uint64_t)(1e9 / rate), next_ns = bp_monotonic_ns();
    int rc = 0;
    while (!stop_requested) {
        st = bp_read_truth(client, &truth);
        int fresh = (st == BP_OK) || first_fresh;
        first_fresh = 0;
        if (st != BP_OK && st != BP_NO_DATA) { fprintf(stderr, "bp_read_truth: %s\n", bp_status_str(st)); rc = 1; break; }
        uint64_t now = bp_monotonic_ns();
        if (fresh) { latest = truth; have_truth = 1; last_truth_ns = now; }
        int due = lockstep ? fresh : (have_truth && now >= next_ns);
        if (due) {
            bp_object_state s;
            memset(&s, 0, sizeof s);
            s.stamp_ns = lockstep ? latest.stamp_ns : now;
            s.pose.x = latest.object.x + gauss(0.002);
            s.pose.y = latest.object.y + gauss(0.002);
            s.pose.theta = latest.object.theta + gauss(0.003);
            s.twist.vx = latest.object_twist.vx + gauss(0.005);
            s.twist.vy = latest.object_twist.vy + gauss(0.005);
            s.twist.omega = latest.object_twist.omega + gauss(0.005);
            s.valid = 1;
            s.source = BP_OBJECT_VISION;
            for (int i = 0; i < n_bad_rules; i++) {
                if (bad[i].n != published + 1) continue;
                const char *k = bad[i].kind;
                if (strcmp(k, "nan") == 0) s.pose.x = NAN;
                else if (strcmp(k, "inf") == 0) s.pose.y = INFINITY;
                else if (strcmp(k, "range") == 0) s.pose.x = 1e6;
                else if (strcmp(k, "stale") == 0) s.stamp_ns = s.stamp_ns > 1000000000ull ? s.stamp_ns - 1000000000ull : 0;
                else if (strcmp(k, "future") == 0) s.stamp_ns += 1000000000ull;
                n_bad++;
            }
            st = bp_publish_object(client, &s);
            if (st != BP_OK) { fprintf(stderr, "bp_publish_object: %s\n", bp_status_str(st)); rc = 1; break; }
            published++;
            if (!lockstep) { next_ns += period_ns; if (next_ns < now) next_ns = now + period_ns; }
        }
        if (have_truth && now - last_truth_ns > 3000000000ull) break;
        if (!fresh) sleep_us(lockstep ? 50 : 1000);
    }
    fprintf(stderr, "published %ld bad %ld\n", published, n_bad);
    bp_close(client);
    return rc;
}
