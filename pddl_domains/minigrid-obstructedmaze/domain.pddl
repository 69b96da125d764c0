; MiniGrid ObstructedMaze: pick up the blue ball behind a locked door. A key may be hidden
; in a box (toggling a box puts the key in its place) and a ball may stand in front of a
; locked door (pick it up, put it down elsewhere). Which rooms, doors, keys, boxes and
; blocking balls a layout has, the ball's room, which key opens which door and which box
; hides which key are its static facts: the problem is rebuilt from each new layout
; (sb3_prl.envs.minigrid_obstructedmaze.obstructedmaze_problem_text).
; STRIPS + typing only (pyperplan has no negative preconditions).
;
; Places: a room, or a doorway (standing on an open door's cell). A door is exactly one
; of locked, closed or open, and a door with a key `unlocked` once it is not locked. A
; door has a side in each of its rooms: the room's one cell next to it, the only cell it
; is faced from and the one a doorway is left onto; (clear ?d ?r): nothing lies there. A
; key, box or blocking ball there is `-before` the door, else a key (while its door is
; locked) or a box is `-in` its room; a used key and a blocking ball put down out of the
; way leave the state. The goal ball never moves: (ball-before ?d ?r) is static. The
; agent faces one `sight`: a door it can use (unlocked, or locked with its key in hand),
; with free hands a box, the ball, a key still needed or in the way, a blocking ball in
; the way; `nothing` else.
(define (domain minigrid-obstructedmaze)
  (:requirements :strips :typing)
  (:types room sight - object thing - sight door key box blocker - thing)
  (:constants ball - thing nothing - sight)
  (:predicates
    (in ?r - room) (in-doorway ?d - door) (facing ?s - sight)
    (locked ?d - door) (closed ?d - door) (open ?d - door) (unlocked ?d - door)
    (clear ?d - door ?r - room)
    (hands-free) (carrying-key ?k - key) (carrying-box ?b - box) (carrying-blocker)
    (carrying-ball)
    (key-in ?k - key ?r - room) (key-before ?k - key ?d - door ?r - room)
    (box-in ?b - box ?r - room) (box-before ?b - box ?d - door ?r - room)
    (blocker-before ?b - blocker ?d - door ?r - room)
    (door-of ?d - door ?r - room) (opens ?k - key ?d - door) (hides ?b - box ?k - key)
    (ball-in ?r - room) (ball-before ?d - door ?r - room))

  ; Every move to a thing starts facing nothing of use: turning away is a step of its own
  ; (a turn or two), so no subgoal has the agent pass a state that the plan does not name.
  (:action turn-away
    :parameters (?t - thing)
    :precondition (facing ?t)
    :effect (and (not (facing ?t)) (facing nothing)))

  (:action go-to-closed-door
    :parameters (?d - door ?r - room)
    :precondition (and (in ?r) (door-of ?d ?r) (clear ?d ?r) (closed ?d) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?d)))

  (:action go-to-open-door
    :parameters (?d - door ?r - room)
    :precondition (and (in ?r) (door-of ?d ?r) (clear ?d ?r) (open ?d) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?d)))

  (:action go-to-locked-door
    :parameters (?d - door ?r - room ?k - key)
    :precondition (and (in ?r) (door-of ?d ?r) (clear ?d ?r) (locked ?d) (carrying-key ?k)
                       (opens ?k ?d) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?d)))

  (:action open-door
    :parameters (?d - door)
    :precondition (and (facing ?d) (closed ?d))
    :effect (and (open ?d) (not (closed ?d))))

  (:action close-door
    :parameters (?d - door)
    :precondition (and (facing ?d) (open ?d))
    :effect (and (closed ?d) (not (open ?d))))

  ; MiniGrid opens the door it unlocks.
  (:action unlock
    :parameters (?d - door ?k - key)
    :precondition (and (facing ?d) (locked ?d) (carrying-key ?k) (opens ?k ?d))
    :effect (and (open ?d) (unlocked ?d) (not (locked ?d))))

  (:action enter-doorway
    :parameters (?d - door ?r - room)
    :precondition (and (facing ?d) (open ?d) (in ?r) (door-of ?d ?r))
    :effect (and (in-doorway ?d) (not (in ?r)) (not (facing ?d)) (facing nothing)))

  ; Doorways are passed with anything in hand.
  (:action leave-doorway
    :parameters (?d - door ?r - room)
    :precondition (and (in-doorway ?d) (door-of ?d ?r) (clear ?d ?r) (facing nothing))
    :effect (and (in ?r) (not (in-doorway ?d))))

  ; From a doorway the agent faces a thing on either side of its door by turning.
  (:action go-to-key-from-doorway
    :parameters (?k - key ?d - door ?r - room)
    :precondition (and (in-doorway ?d) (door-of ?d ?r) (key-before ?k ?d ?r) (hands-free)
                       (facing nothing))
    :effect (and (not (facing nothing)) (facing ?k)))

  (:action go-to-box-from-doorway
    :parameters (?b - box ?d - door ?r - room)
    :precondition (and (in-doorway ?d) (door-of ?d ?r) (box-before ?b ?d ?r) (hands-free)
                       (facing nothing))
    :effect (and (not (facing nothing)) (facing ?b)))

  (:action go-to-blocker-from-doorway
    :parameters (?b - blocker ?d - door ?r - room)
    :precondition (and (in-doorway ?d) (door-of ?d ?r) (blocker-before ?b ?d ?r) (hands-free)
                       (facing nothing))
    :effect (and (not (facing nothing)) (facing ?b)))

  (:action go-to-ball-from-doorway
    :parameters (?d - door ?r - room)
    :precondition (and (in-doorway ?d) (ball-before ?d ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ball)))

  (:action go-to-key
    :parameters (?k - key ?r - room)
    :precondition (and (in ?r) (key-in ?k ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?k)))

  (:action pick-up-key
    :parameters (?k - key ?r - room)
    :precondition (and (facing ?k) (key-in ?k ?r) (hands-free))
    :effect (and (carrying-key ?k) (not (key-in ?k ?r)) (not (hands-free))
                 (not (facing ?k)) (facing nothing)))

  (:action go-to-key-before
    :parameters (?k - key ?d - door ?r - room)
    :precondition (and (in ?r) (door-of ?d ?r) (key-before ?k ?d ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?k)))

  (:action pick-up-key-before
    :parameters (?k - key ?d - door ?r - room)
    :precondition (and (facing ?k) (door-of ?d ?r) (key-before ?k ?d ?r) (hands-free))
    :effect (and (carrying-key ?k) (clear ?d ?r) (not (key-before ?k ?d ?r)) (not (hands-free))
                 (not (facing ?k)) (facing nothing)))

  ; A key is put down on the free cell ahead, in a room: from a doorway it would land
  ; before the door. Still needed, it is then faced.
  (:action drop-needed-key
    :parameters (?k - key ?d - door ?r - room)
    :precondition (and (carrying-key ?k) (opens ?k ?d) (locked ?d) (in ?r) (facing nothing))
    :effect (and (hands-free) (key-in ?k ?r) (not (carrying-key ?k))
                 (not (facing nothing)) (facing ?k)))

  (:action drop-used-key
    :parameters (?k - key ?d - door ?r - room)
    :precondition (and (carrying-key ?k) (opens ?k ?d) (unlocked ?d) (in ?r) (facing nothing))
    :effect (and (hands-free) (not (carrying-key ?k))))

  (:action go-to-box
    :parameters (?b - box ?r - room)
    :precondition (and (in ?r) (box-in ?b ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?b)))

  (:action open-box
    :parameters (?b - box ?k - key ?r - room)
    :precondition (and (facing ?b) (box-in ?b ?r) (hides ?b ?k))
    :effect (and (key-in ?k ?r) (facing ?k) (not (box-in ?b ?r)) (not (facing ?b))))

  (:action go-to-box-before
    :parameters (?b - box ?d - door ?r - room)
    :precondition (and (in ?r) (door-of ?d ?r) (box-before ?b ?d ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ?b)))

  (:action open-box-before
    :parameters (?b - box ?k - key ?d - door ?r - room)
    :precondition (and (facing ?b) (door-of ?d ?r) (box-before ?b ?d ?r) (hides ?b ?k))
    :effect (and (key-before ?k ?d ?r) (facing ?k) (not (box-before ?b ?d ?r)) (not (facing ?b))))

  (:action go-to-blocker
    :parameters (?b - blocker ?d - door ?r - room)
    :precondition (and (in ?r) (door-of ?d ?r) (blocker-before ?b ?d ?r) (hands-free)
                       (facing nothing))
    :effect (and (not (facing nothing)) (facing ?b)))

  (:action pick-up-blocker
    :parameters (?b - blocker ?d - door ?r - room)
    :precondition (and (facing ?b) (door-of ?d ?r) (blocker-before ?b ?d ?r) (hands-free))
    :effect (and (carrying-blocker) (clear ?d ?r) (not (blocker-before ?b ?d ?r))
                 (not (hands-free)) (not (facing ?b)) (facing nothing)))

  ; Anywhere in a room but before a door (the subgoal keeps every clear side clear).
  (:action drop-blocker
    :parameters (?r - room)
    :precondition (and (carrying-blocker) (in ?r) (facing nothing))
    :effect (and (hands-free) (not (carrying-blocker))))

  ; Plans never pick a box up (it is opened where it lies), a controller may.
  (:action drop-box
    :parameters (?b - box ?r - room)
    :precondition (and (carrying-box ?b) (in ?r) (facing nothing))
    :effect (and (hands-free) (box-in ?b ?r) (not (carrying-box ?b))
                 (not (facing nothing)) (facing ?b)))

  (:action go-to-ball
    :parameters (?r - room)
    :precondition (and (in ?r) (ball-in ?r) (hands-free) (facing nothing))
    :effect (and (not (facing nothing)) (facing ball)))

  (:action pick-up-ball
    :parameters (?r - room)
    :precondition (and (facing ball) (hands-free) (ball-in ?r))
    :effect (and (carrying-ball) (not (hands-free)) (not (facing ball)) (facing nothing))))
