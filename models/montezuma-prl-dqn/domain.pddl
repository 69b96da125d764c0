; Montezuma's Revenge, first room. STRIPS + typing only (pyperplan has no negative
; preconditions or conditional effects).
;
; A place is a spot the player can stand on (or hang from: the rope); (adjacent a b)
; lists the moves the game really allows, jumps included, so a plan is a route.
; No place is only reachable in mid-air: the key is taken from the place under it
; (key-place), by a jump that lands back there, so taking it is one subgoal.
; Doors are places too: standing at a door with the key opens it and, as in the game,
; uses the key up. Taking the key gives 100 points, a door 300.
;
; Losing a life shows as (dead) during the death animation; the game then puts the
; player back on the start platform, holding whatever it held: that is (respawn).
; STRIPS has no "not dead" precondition, hence its complement (alive): a dead player
; cannot move, so a plan made during the death animation starts with the respawn.
(define (domain montezuma)
  (:requirements :strips :typing)
  (:types
    place - object
    door - place)
  (:predicates
    (at ?p - place)
    (adjacent ?from ?to - place)
    (key-place ?p - place)
    (respawn-place ?p - place)
    (key-available)
    (has-key)
    (door-open ?d - door)
    (a-door-open)
    (alive)
    (dead))

  (:action move
    :parameters (?from ?to - place)
    :precondition (and (alive) (at ?from) (adjacent ?from ?to))
    :effect (and (at ?to) (not (at ?from))))

  (:action take-key
    :parameters (?p - place)
    :precondition (and (alive) (at ?p) (key-place ?p) (key-available))
    :effect (and (has-key) (not (key-available))))

  (:action open-door
    :parameters (?d - door)
    :precondition (and (alive) (at ?d) (has-key))
    :effect (and (door-open ?d) (a-door-open) (not (has-key))))

  (:action respawn
    :parameters (?from ?to - place)
    :precondition (and (dead) (at ?from) (respawn-place ?to))
    :effect (and (alive) (at ?to) (not (at ?from)) (not (dead)))))
