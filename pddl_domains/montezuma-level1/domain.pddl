; Montezuma's Revenge, level 1: 22 rooms (15 and 16 were never reached, so they are left
; out). STRIPS + typing only (pyperplan has no negative preconditions or numbers).
; Every fact was read off the emulator: benchmarks/results/montezuma_level1/ (map.json,
; paths.json, README.md); the places' RAM rectangles are in
; sb3_prl/envs/montezuma_level1.py, and problem.pddl is written by it.
;
; A place is a spot of one room the player stands on. (adjacent a b) is a move inside a
; room, (exit a b) a screen edge or a ladder's end into the next room: a right exit
; (x >= 149, y 235) arrives at the left edge of the room to the right (x 1), a ladder's
; foot (77, 134) at the top of the ladder below (77, 254), and back. The room is the
; place's prefix (r4-...), so no room fact is needed.
;
; A door blocks its passage (through) until it is opened from a place beside it; as in
; the game, that uses up a key. The keys held are a count (keys-0 < keys-1 < keys-2):
; the game shows two key bits (0x02, 0x04), and 4 keys for 6 doors means a plan must
; keep two for room 17. Items lie at a place and are taken from it (a jump from it lands
; back there, as room 1's key does): keys, tools (held: sword, torch, amulet) and jewels
; (score only). The sword is used up by killing a monster (skulls, spiders, room 18's).
; Points are static facts (worth ?thing ?score): a planner cannot add them up.
;
; Hazards are left out, as in room 1's domain: what kills (lasers in rooms 0, 7 and 12,
; snakes in 9, 11 and 22, pits in 10, 18, 20 and 22, falls) is what the adjacency does
; not list, and a monster is crossed without the sword by a jump. With the sword, the
; game kills any monster touched: a plan that carries it past one is cut by a deviation.
;
; Losing a life shows as (dead) during the death animation; the game puts the player back
; where it last entered the room, holding what it held. The model has no fact for the
; last entry (deleting the old one would need it as a parameter of every exit, and
; grounding that is too slow), so (respawn) only makes the player alive: the detector
; sets the place to the room's entry, and the next plan starts from there.
(define (domain montezuma-level1)
  (:requirements :strips :typing)
  (:types
    place count score thing - object
    door item monster - thing
    key tool jewel - item)
  (:constants sword - tool)
  (:predicates
    (at ?p - place)
    (adjacent ?from ?to - place)
    (exit ?from ?to - place)
    (door-at ?d - door ?p - place)
    (through ?d - door ?from ?to - place)
    (closed ?d - door)
    (open ?d - door)
    (lies-at ?t - thing ?p - place)
    (present ?t - thing)
    (taken ?i - item)
    (killed ?m - monster)
    (has ?t - tool)
    (keys ?n - count)
    (one-more ?n ?m - count)
    (worth ?t - thing ?s - score)
    (alive)
    (dead))

  (:action move
    :parameters (?from ?to - place)
    :precondition (and (alive) (at ?from) (adjacent ?from ?to))
    :effect (and (at ?to) (not (at ?from))))

  (:action leave-room
    :parameters (?from ?to - place)
    :precondition (and (alive) (at ?from) (exit ?from ?to))
    :effect (and (at ?to) (not (at ?from))))

  ; The door opens on contact with a key held; the count goes down by one.
  (:action open-door
    :parameters (?d - door ?p - place ?n ?m - count)
    :precondition (and (alive) (at ?p) (door-at ?d ?p) (closed ?d) (keys ?n) (one-more ?m ?n))
    :effect (and (open ?d) (keys ?m) (not (closed ?d)) (not (keys ?n))))

  (:action pass-door
    :parameters (?d - door ?from ?to - place)
    :precondition (and (alive) (at ?from) (open ?d) (through ?d ?from ?to))
    :effect (and (at ?to) (not (at ?from))))

  ; With two keys held a third cannot be taken: its inventory bit was never seen.
  (:action take-key
    :parameters (?k - key ?p - place ?n ?m - count)
    :precondition (and (alive) (at ?p) (lies-at ?k ?p) (present ?k) (keys ?n) (one-more ?n ?m))
    :effect (and (taken ?k) (keys ?m) (not (present ?k)) (not (keys ?n))))

  (:action take-tool
    :parameters (?t - tool ?p - place)
    :precondition (and (alive) (at ?p) (lies-at ?t ?p) (present ?t))
    :effect (and (taken ?t) (has ?t) (not (present ?t))))

  (:action take-jewel
    :parameters (?j - jewel ?p - place)
    :precondition (and (alive) (at ?p) (lies-at ?j ?p) (present ?j))
    :effect (and (taken ?j) (not (present ?j))))

  (:action kill
    :parameters (?m - monster ?p - place)
    :precondition (and (alive) (at ?p) (lies-at ?m ?p) (present ?m) (has sword))
    :effect (and (killed ?m) (not (present ?m)) (not (has sword))))

  (:action respawn
    :parameters (?p - place)
    :precondition (and (dead) (at ?p))
    :effect (and (alive) (not (dead)))))
